"""Sphinx extension: an image's alt text is its figure's caption.

myst-nb writes each figure a notebook produced as an image named by the hash of its
bytes, and with no alt text of its own the HTML writer uses that file name as the
image's ``alt``. This sets the ``alt`` of every image inside a figure to the
figure's caption (without its number), so a screen reader, or a reader whose image
did not load, gets the caption instead of a hash.
"""

from docutils import nodes


def _caption_alt(app, doctree, docname):
    for figure in doctree.findall(nodes.figure):
        caption = next(iter(figure.findall(nodes.caption)), None)
        if caption is None:
            continue
        text = " ".join(caption.astext().split())
        for image in figure.findall(nodes.image):
            image["alt"] = text


def setup(app):
    app.connect("doctree-resolved", _caption_alt)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
