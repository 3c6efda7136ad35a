"""The kernel the chapters run on: IPython's own (ipykernel), started by the book's pipeline as
``python -m dkrc_lib.book.kernel -f CONNECTION_FILE`` where the kernel's specification names
``-m ipykernel_launcher``; it differs only in what it leaves out at start (:func:`skip_unused_imports`),
which the command line (``python -m dkrc_lib``) leaves out too.

This module imports nothing of the library.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["MODULE", "UNUSED", "skip_unused_imports", "main"]

MODULE = "dkrc_lib.book.kernel"
"""What the pipeline runs with ``python -m`` in place of ``ipykernel_launcher``."""

UNUSED = ("rfc3987_syntax",)
"""Optional modules that a chapter's process would import and never use:

* ``rfc3987_syntax``: jsonschema (which nbformat imports, and with it papermill, jupytext and
  myst-nb's ``glue``) imports it, where it is installed, for its ``iri`` and ``iri-reference``
  format checks; at import it builds 35 Earley parsers of RFC 3987's grammar, 2 to 3 s of CPU in
  each process (python-jsonschema/jsonschema#1428). No schema of nbformat, of Jupyter or of the
  book checks those formats; jsonschema leaves the two checks out when the module is absent.
"""


def skip_unused_imports() -> None:
    """Mark the modules of :data:`UNUSED` absent in this process (``import`` of one raises
    ``ImportError``, as where it is not installed), unless one was imported already."""
    for name in UNUSED:
        sys.modules.setdefault(name, None)


def main() -> None:
    """ipykernel's launcher (``ipykernel_launcher``), after :func:`skip_unused_imports`."""
    skip_unused_imports()
    if sys.path and (sys.path[0] == "" or Path(sys.path[0]) == Path.cwd()):  # as ipykernel_launcher: IPython
        del sys.path[0]  # puts the working folder back on the path once its own modules are loaded
    from ipykernel import kernelapp

    kernelapp.launch_new_instance()


if __name__ == "__main__":
    main()
