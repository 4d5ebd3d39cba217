"""The errors of omnitrack. Each message names its cause in one line; the `omnitrack` command
(omnitrack.cli) alone turns them into an `error: ...` line and an exit status."""


class OmnitrackError(Exception):
    """Base of every error that the tools report to the user."""


class InputError(OmnitrackError):
    """Bad input: a file, a key, an argument, or a build artefact that is missing."""


class RunError(OmnitrackError):
    """A bench run that started and then failed: a process died, a step was lost, it diverged."""


class DamagedLogError(InputError):
    """A log whose events are damaged before any could be read: exit 3, as for a log read up
    to a cut, apart from a file that is no log at all (exit 2)."""
