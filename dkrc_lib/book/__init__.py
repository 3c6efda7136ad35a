"""The book's machinery: run ``profiles``, ``paths``, the ``paper``'s values and claims, the claims
``ledger``, the chapters' ``parameters``, the ``pipeline`` (papermill, then Jupyter Book), ``plots``, ``animation`` (games played in the page)
and ``pages`` (what a chapter's page shows)."""
