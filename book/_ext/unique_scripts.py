"""Sphinx extension: include each script once per page.

sphinx-thebe (which Jupyter Book 1.x always loads) adds its inline configuration
script once per read of the sources, so pages of a build that reads twice get it
twice and the browser logs ``Uncaught SyntaxError: Identifier 'THEBE_JS_URL' has
already been declared``. This drops the repeats from each page's scripts.
"""


def _unique_scripts(app, pagename, templatename, context, doctree):
    scripts = context.get("script_files")
    if not scripts:
        return
    seen, unique = set(), []
    for script in scripts:
        # an inline script (its text in the "body" attribute) comes once with filename None, once with ""
        key = (getattr(script, "filename", None) or "", repr(sorted(getattr(script, "attributes", {}).items())))
        if key not in seen:
            seen.add(key)
            unique.append(script)
    scripts[:] = unique


def setup(app):
    app.connect("html-page-context", _unique_scripts, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
