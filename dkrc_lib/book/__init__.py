"""The book's machinery: run ``profiles``, ``paths``, the ``paper``'s values and claims, the claims
``ledger``, the chapters' ``parameters``, the ``pipeline`` (papermill, then Jupyter Book) and ``plots``."""
