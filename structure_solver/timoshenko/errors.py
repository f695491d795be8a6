"""Input errors found while building the structure (they pass the schema but are still wrong)."""


class StructureInputError(ValueError):
    """A case value that cannot be used, e.g. a support point that is not on the structure.

    key_path: location inside the `structure:` section, e.g. ("supports", 0, "point").
    """

    def __init__(self, message: str, key_path: tuple = ()):
        super().__init__(message)
        self.key_path = tuple(key_path)
