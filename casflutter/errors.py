"""Project exceptions and the one warning class (bottom layer: imports nothing of ours)."""


class CaseError(ValueError):
    """Bad input: the message names the file, the key path and the problem, on one line."""


class NonPhysicalError(CaseError):
    """Parameter values for which the model is not physical (e.g. a mass matrix that is not
    positive definite: a section with r_alpha^2 < x_alpha^2)."""


class ConvergenceError(RuntimeError):
    """A solver did not converge and the caller asked for ``on_failure="raise"``."""


class CasflutterWarning(UserWarning):
    """The one warning class of the project."""


def handle_failure(result, on_failure: str):
    """Apply the failure policy to a result with ``success`` and ``message``.

    ``on_failure`` is ``"return"`` (give the result back), ``"warn"`` or ``"raise"``.
    """
    import warnings

    if on_failure not in ("return", "warn", "raise"):
        raise ValueError(f"on_failure must be 'return', 'warn' or 'raise', not {on_failure!r}")
    if not result.success:
        # the result's summary names the solver and the problem (its first line: one line,
        # as the CLI prints it); the bare message alone need not say which solver failed
        summary = getattr(result, "summary", None)
        text = summary().splitlines()[0] if callable(summary) else ""
        text = text if result.message in text else result.message
        if on_failure == "raise":
            raise ConvergenceError(text)
        if on_failure == "warn":
            warnings.warn(text, CasflutterWarning, stacklevel=3)
    return result
