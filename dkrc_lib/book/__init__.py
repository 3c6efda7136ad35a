"""The book's machinery: parameters, inputs, the pipeline, the ledger, plots, animations, pages (see the README's table "The library" for what each module holds)."""
