"""A mixin for objects that own a resource and are closed by ``with``.

``with obj:`` gives ``obj`` itself and calls ``obj.close()`` on the way out, however
the block ends; exceptions are never swallowed. The class defines ``close``.

Examples
--------
>>> class File(Closing):
...     closed = False
...     def close(self) -> None:
...         self.closed = True
>>> with File() as f:
...     pass
>>> f.closed
True
"""

from __future__ import annotations

from types import TracebackType
from typing import Self

__all__ = ["Closing"]


class Closing:
    """``__enter__`` returns ``self``; ``__exit__`` calls ``self.close()``."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
