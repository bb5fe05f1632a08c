"""``buccalmass explore``: the model in a browser page (Panel), served from this machine.

The page's JavaScript (Bokeh, Panel) is served by the local server itself (Bokeh's
``server`` resources), never fetched from a CDN, so the page works without internet.
"""

from __future__ import annotations

import os
import signal
import socket
from pathlib import Path
from typing import Optional

import typer

from .common import parameters
from ..errors import InputError


def _check_port(port: int) -> None:
    if not 1 <= port <= 65535:
        raise InputError(f"--port {port}: not a TCP port (1-65535)")
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            raise InputError(f"--port {port}: already in use on 127.0.0.1; choose another, e.g. --port {port + 1}") from None


def serve(port: int, show: bool, params_file: Optional[Path] = None, address: str = "127.0.0.1"):
    """Serve the explorer on ``address:port`` until interrupted (Bokeh server resources).

    Parameters
    ----------
    port : int
        TCP port.
    show : bool
        Open a browser on the page.
    params_file : Path or None
        ``--params`` file of overrides to start from.
    address : str
        Address to listen on.

    Returns
    -------
    object
        What :func:`panel.serve` returns once the server stops.
    """
    os.environ["BOKEH_RESOURCES"] = "server"  # read when Bokeh resolves its resources: JS from this server
    try:
        import panel as pn
    except ImportError as exc:
        raise InputError(f"the explorer needs Panel and Bokeh ({exc}): pip install 'buccalmass[explore]'") from None

    from ..explorer.app import create_app

    base = parameters(None, params_file)
    pn.extension(inline=False)
    origins = [f"127.0.0.1:{port}", f"localhost:{port}"]
    return pn.serve({"/": lambda: create_app(base, str(params_file) if params_file else None)}, port=port, address=address,
                    websocket_origin=origins, show=show, title="buccalmass explorer", verbose=False, threaded=False)


def run(port: int, no_browser: bool, params_file: Optional[Path]) -> None:
    """Check the inputs, serve the explorer until interrupted; exit 130 (SIGINT) or 143 (SIGTERM).

    Parameters
    ----------
    port : int
        Port on 127.0.0.1 to serve the page on.
    no_browser : bool
        Do not open a browser (print the address only).
    params_file : Path or None
        ``--params`` file of overrides to start from.
    """
    parameters(None, params_file)  # a bad file fails now, in one line
    _check_port(port)
    typer.echo(f"buccalmass explorer at http://127.0.0.1:{port}/ (Ctrl-C to stop)")
    stopped_by = []

    def stop(signum, frame):  # the server swallows KeyboardInterrupt and returns; remember why it stopped
        stopped_by.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        serve(port, not no_browser, params_file)
    except KeyboardInterrupt:
        pass
    raise SystemExit(143 if signal.SIGTERM in stopped_by else 130)
