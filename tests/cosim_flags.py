"""The command line's names of the Settings fields, for tests of the engine's messages:
``str(error)`` names a field as Settings does, ``error.phrased(FLAGS)`` as the command
line does."""
from ssp.cli import FLAGS


def both_phrasings(error) -> tuple[str, str]:
    """(as Python says it, as the command line says it) of a SettingsError."""
    return str(error), error.phrased(FLAGS)


def python_phrasing(cli_text: str) -> str:
    """The command line's text with each flag named as the Settings field."""
    for field, flag in FLAGS.items():
        cli_text = cli_text.replace(flag, field)
    return cli_text
