"""The one helper that turns a matplotlib Figure into file contents (PNG or SVG bytes).

maglab's plotting functions return :class:`matplotlib.figure.Figure` objects built without pyplot, so no
module of maglab selects or changes matplotlib's backend; bytes are made only where a file is written.
"""

import io

FORMATS = ("png", "svg")


def figure_bytes(figure, fmt="png", dpi=110):
    """Contents of ``figure`` saved as ``fmt`` ("png" or "svg"; SVG text stays text) at ``dpi`` dots per inch.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure (any canvas: saving needs no pyplot and no backend choice).
    fmt : str
        File format: one of :data:`FORMATS` (what the commands write by default), or another format matplotlib
        saves, e.g. "pdf".
    dpi : float
        Resolution of raster formats, in dots per inch.

    Returns
    -------
    bytes
        The file contents.
    """
    import matplotlib  # loaded already, with the figure; not at import (start-up time of commands that draw nothing)

    buffer = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none"}):   # SVG text stays text (searchable, editable)
        figure.savefig(buffer, format=fmt, bbox_inches="tight", dpi=dpi)
    return buffer.getvalue()
