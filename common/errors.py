"""The project's error hierarchy: what a caller must be able to tell apart.

- :class:`Rejected` — an input a core refuses (a message, a command, a parameter, a
  request): the sender's fault. The service runtime answers it on ``<root>/<service>/error``
  with ``str(exc)`` as the reason and carries on.
- Anything else raised while handling an input is an internal error: the runtime logs its
  traceback and reports it as ``internal error: …``, so a NumPy shape bug is never
  presented as the user's fault.

``Rejected`` is a ``ValueError``: code that validates input and catches ``ValueError`` keeps
working, but the runtime catches ``Rejected`` only.
"""

from __future__ import annotations


class TandemError(Exception):
    """Base of every error tandem raises on purpose."""


class Rejected(TandemError, ValueError):
    """An input refused by a core; ``str(exc)`` says which field and why."""
