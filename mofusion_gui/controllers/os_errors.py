"""An OS error said in the user's words: what every controller that writes files tells the window."""
from __future__ import annotations

import errno


def why(e: BaseException) -> str:
    """An OS error in the user's words (a full disk, a read-only folder), else its own message."""
    if isinstance(e, OSError) and isinstance(getattr(e, "message", None), str):
        return e.message                      # core.io.atomic.WriteError says it all, file and reason
    if isinstance(e, OSError):
        where = f" ({e.filename})" if getattr(e, "filename", None) else ""
        if e.errno == errno.ENOSPC:
            return f"the disk is full{where}; the previous file is unchanged"
        if e.errno == errno.EROFS:
            return f"the folder is on a read-only disk{where}; the previous file is unchanged"
        if e.errno in (errno.EACCES, errno.EPERM):
            return f"no permission to write there{where}; the previous file is unchanged"
        if e.errno == errno.EDQUOT:
            return f"the disk quota is used up{where}; the previous file is unchanged"
    return str(e)
