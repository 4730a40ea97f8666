"""The control port: one UDP datagram per request, one JSON reply, bound to localhost by default.

Requests (text): `status`, `rotate` (start a new segment now), `reload` (as
SIGHUP), `calibrate` (session pose calibration on the device: hold pose A,
then pose B; the result is stored as STATE_DIR/pose.toml). Anyone who can
reach the port can do these, hence localhost unless configured otherwise.
"""
from __future__ import annotations

import json
import logging
import socket
import threading

from .config import ControlConfig

log = logging.getLogger("recorderd.control")


class ControlPort(threading.Thread):
    def __init__(self, cfg: ControlConfig, service):
        super().__init__(name="control", daemon=True)
        self.svc = service
        try:
            info = socket.getaddrinfo(cfg.bind, cfg.port, type=socket.SOCK_DGRAM)[0]
            self.sock = socket.socket(info[0], socket.SOCK_DGRAM)
            self.sock.bind(info[4])
        except (OSError, UnicodeError) as e:
            raise OSError(f'control.bind "{cfg.bind}", control.port {cfg.port}: cannot bind '
                          f"({getattr(e, 'strerror', None) or e})") from None
        self.sock.settimeout(0.5)
        self.address = self.sock.getsockname()
        self._closing = False
        log.info("control port on %s:%d", *self.address[:2])

    def run(self) -> None:
        while not self._closing:
            try:
                data, peer = self.sock.recvfrom(512)
            except socket.timeout:
                continue
            except OSError:
                return
            reply = self.handle(data.decode(errors="replace").strip())
            try:
                self.sock.sendto(json.dumps(reply).encode(), peer)
            except OSError:
                pass

    def handle(self, req: str) -> dict:
        svc = self.svc
        if req == "status":
            st = svc.status
            out = {"ok": True, "status": st.to_dict() if st else None}
            if svc.live:
                out["calibration"] = svc.live.cal.identity
                out["pose"] = svc.live.pose_result
            return out
        if req == "rotate":
            svc.request_rotate()
            return {"ok": True}
        if req == "reload":
            svc.request_reload()
            return {"ok": True}
        if req == "calibrate":
            if not svc.live:
                return {"ok": False, "error": "decode.enabled = false: nothing to calibrate"}
            msg = svc.live.request_pose_calibration()
            return {"ok": msg.startswith("waiting"), "pose": msg}
        return {"ok": False, "error": f"unknown request {req[:40]!r}; expected status, rotate, "
                                      "reload or calibrate"}

    def close(self) -> None:
        self._closing = True
        self.join(1.0)
        self.sock.close()
