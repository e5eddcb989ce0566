"""The one exception type for bad user input."""

import re


class InputError(Exception):
    """Bad input: the message names the source (file or option), the field and the reason.

    The CLI prints ``str(error)`` on one line and exits with code 2: line breaks inside a reason (a
    library's own message may hold them, e.g. SQLite quoting a damaged schema) become spaces.
    """

    def __init__(self, source: str, field: str, reason: str):
        reason = re.sub(r"\s*[\r\n]+\s*", " ", str(reason))
        self.source, self.field, self.reason = str(source), field, reason
        super().__init__(f"{self.source}: {field}: {reason}" if field else f"{self.source}: {reason}")
