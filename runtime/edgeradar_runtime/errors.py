"""Runtime errors: one line, what and where (the runtime's own; no edgeradar import)."""


class RuntimeInputError(ValueError):
    """Input handed to the runtime is malformed (shape, NaN, order, capacity)."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


class BundleError(RuntimeError):
    """A bundle is missing files, corrupt, or of an unsupported format version."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
