"""The README's examples run as written (the Gymnasium one is checked in test_env.py)."""

from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_library_example_solves_its_target(capsys):
    """The 'library, in a few lines' example runs and reports a converged solve."""
    text = README.read_text()
    block = text.split("The library, in a few lines:", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out.split()
    assert out[0] == "converged"
    assert float(out[2]) <= 1e-5 and float(out[4]) <= 1e-4


def test_readme_quick_start_has_exactly_the_two_commands():
    """Quick start names one install-and-run and one install-and-test command, the ones CI runs."""
    text = README.read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    commands = [b.split("```", 1)[0].strip() for b in quick.split("```sh")[1:]]
    assert commands == ["pip install . && ikbench run --quick",
                        "pip install '.[test,plots,peers,distributed]' && pytest"]
    ci = (README.parent / ".ci" / "run").read_text()
    assert "'.[test,plots,peers,distributed]'" in ci and "\npytest\n" in ci
