"""Running the command line in-process, shared by the tests of its failure modes."""

from layoutopt.cli import main


def cli(capsys, *args) -> tuple[int, str]:
    """Exit status and stderr of ``layoutopt ARGS`` (argparse errors exit through SystemExit)."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err
