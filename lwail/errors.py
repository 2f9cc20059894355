"""The exceptions the CLI turns into a single clear line and a non-zero exit."""

import errno


class UserError(Exception):
    """Bad input from the user: an unknown name, a bad value, an unreadable file.

    The message is one line saying what is wrong and what is valid.
    """


class RunFailed(Exception):
    """A run that had started stopped (it diverged, the disk filled): its folder says `failed`
    and why, its traceback is in its log; the message is one line naming both."""


def choose(kind: str, name: str, valid: list[str] | tuple[str, ...]) -> str:
    """Return `name` if it is one of `valid`, else raise a UserError listing the choices."""
    if name not in valid:
        raise UserError(f"unknown {kind} {name!r}; valid: {', '.join(valid)}")
    return name


def first_line(exc: BaseException) -> str:
    """`Type: message` of an exception, its message cut to its first sentence: libraries
    (torch's loader) explain over several lines, and a UserError is one."""
    lines = str(exc).strip().splitlines()
    sentence = lines[0].split(". ")[0].rstrip(".") if lines else ""
    return f"{type(exc).__name__}: {sentence}".rstrip(": ")


NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


def no_space(exc: BaseException) -> str | None:
    """'no space left on device writing PATH' for a write that found the disk full (or the quota
    spent), else None: the one line any command ends in then."""
    if not isinstance(exc, OSError) or exc.errno not in NO_SPACE:
        return None
    return "no space left on device" + (f" writing {exc.filename}" if exc.filename else "")
