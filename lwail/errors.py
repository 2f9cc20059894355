"""The one exception type the CLI turns into a single clear line and a non-zero exit."""


class UserError(Exception):
    """Bad input from the user: an unknown name, a bad value, an unreadable file.

    The message is one line saying what is wrong and what is valid.
    """


def choose(kind: str, name: str, valid: list[str] | tuple[str, ...]) -> str:
    """Return `name` if it is one of `valid`, else raise a UserError listing the choices."""
    if name not in valid:
        raise UserError(f"unknown {kind} {name!r}; valid: {', '.join(valid)}")
    return name
