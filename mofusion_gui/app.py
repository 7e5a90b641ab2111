"""``mofusion-gui``: the MoFusion Studio editor.

By default it opens the bundled demo model and demo song; ``--checkpoint``, ``--audio`` and ``--project``
open others.
"""
from __future__ import annotations

import argparse
import logging
import signal
import socket
import sys
from pathlib import Path


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mofusion-gui", description="MoFusion Studio: generate, watch and edit "
                                "diffusion-generated dances to your music.")
    p.add_argument("--checkpoint", type=Path, default=None,
                   help="checkpoint folder or .safetensors file (default: the bundled demo model)")
    p.add_argument("--audio", type=Path, default=None, help="song to open (default: the bundled demo song)")
    p.add_argument("--project", type=Path, default=None, help="a .mofusion project to open")
    p.add_argument("--device", default="auto", help="torch device: auto, cpu, cuda, cuda:N or mps")
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: all cores but one, left to the interface)")
    p.add_argument("--no-recovery", action="store_true", help="do not offer to restore a crashed session")
    return p


def close_on_signals(app, window, signals=(signal.SIGTERM, signal.SIGINT, signal.SIGHUP)):
    """A logout, ``kill`` or Ctrl+C closes the window as Quit does (autosaves discarded, worker stopped).

    Python runs signal handlers only between bytecodes, never while Qt's event loop waits in C; the handler's
    wake-up byte on a socket makes the event loop call back into Python at once."""
    from PySide6.QtCore import QSocketNotifier

    ours, theirs = socket.socketpair()
    ours.setblocking(False)
    theirs.setblocking(False)
    signal.set_wakeup_fd(theirs.fileno(), warn_on_full_buffer=False)
    got: list[int] = []
    for sig in signals:
        signal.signal(sig, lambda signum, _frame: got.append(signum))
    notifier = QSocketNotifier(ours.fileno(), QSocketNotifier.Type.Read, app)

    def wake() -> None:
        try:
            ours.recv(64)
        except BlockingIOError:
            pass
        if got:
            logging.getLogger(__name__).info("signal %d: closing MoFusion Studio", got[-1])
            window.close()
            app.quit()
    notifier.activated.connect(wake)
    app._mofusion_signal_sockets = (ours, theirs, notifier)     # keep them alive with the app
    return notifier


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(sys.argv[1:] if argv is None else argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    from PySide6.QtWidgets import QApplication

    from core.paths import demo_checkpoint, demo_song  # light: torch loads in the worker, not before the window

    # the application must exist before any Qt GUI object (the shortcut table builds QKeySequences)
    app = QApplication.instance() or QApplication(sys.argv[:1])

    from .main_window import MainWindow

    app.setApplicationName("MoFusion Studio")
    app.setOrganizationName("MoFusion")

    checkpoint = args.checkpoint
    if checkpoint is None:
        checkpoint = demo_checkpoint()
        if not checkpoint.exists():
            print(f"mofusion-gui: the bundled demo model is missing ({checkpoint}); pass --checkpoint",
                  file=sys.stderr)
            return 2
    audio = args.audio
    if audio is None and args.project is None:
        try:
            audio = demo_song()
        except FileNotFoundError as e:
            print(f"mofusion-gui: {e}; opening without a song", file=sys.stderr)
    for what, path in (("song", audio), ("project", args.project)):
        if path is not None and not Path(path).exists():
            print(f"mofusion-gui: the {what} {path} does not exist", file=sys.stderr)
            return 2

    window = MainWindow(checkpoint=checkpoint, audio=audio, project=args.project, threads=args.threads,
                        device=args.device, offer_recovery=not args.no_recovery)
    close_on_signals(app, window)
    window.show()
    return int(app.exec())


if __name__ == "__main__":
    sys.exit(main())
