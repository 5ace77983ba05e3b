"""The photographer's camera: trigger shots, collect the photos, queue the useful ones for the GCS.

In the simulator a shot is a CaptureRequest on `sim/camera/<id>/capture` and the world answers a
PhotoRecord on `sim/camera/<id>/photo`; a real camera driver would fill the same records. Triggers
never block, so shots can be taken while the drone flies through a capture window. Every photo
that shows a POI goes into the GCS link's outbox and stays there until the GCS acknowledges it.
"""

from __future__ import annotations

import logging
import time

from agents.node import AgentContext
from protocol import keys, topics
from protocol.messages import GOOD_PHOTO_Q, CaptureRequest, PhotoRecord

log = logging.getLogger(__name__)


class Camera:
    def __init__(self, ctx: AgentContext) -> None:
        self.ctx = ctx
        self._inbox = ctx.bus.subscribe(keys.camera_photo(ctx.bus.ns, ctx.drone_id), PhotoRecord, capacity=128)
        self._seq = 0
        self.waiting: set[str] = set()
        self.best_q: dict[str, float] = {}  # poi id -> best quality this camera has seen

    def trigger(self) -> str:
        ctx = self.ctx
        self._seq += 1
        pid = f"{ctx.drone_id}/p{self._seq:04d}"
        ctx.bus.publish(
            keys.camera_capture(ctx.bus.ns, ctx.drone_id),
            CaptureRequest(t_s=ctx.clock.now_s(), drone_id=ctx.drone_id, photo_id=pid),
        )
        self.waiting.add(pid)
        return pid

    def poll(self) -> list[PhotoRecord]:
        """Photos that arrived since the last poll (the useful ones are queued for the GCS)."""
        got = []
        for _key, photo in self._inbox.drain():
            if photo.photo_id not in self.waiting:
                continue
            self.waiting.discard(photo.photo_id)
            if photo.pois:
                self.ctx.link.queue(topics.PHOTO, photo.photo_id, photo)
                for p in photo.pois:
                    self.best_q[p.poi_id] = max(self.best_q.get(p.poi_id, 0.0), p.q)
            got.append(photo)
        return got

    def settle(self, timeout_wall_s: float = 2.0) -> None:
        """Wait (briefly) for the answers to every shot still outstanding."""
        deadline = time.monotonic() + timeout_wall_s
        while self.waiting and time.monotonic() < deadline:
            self.poll()
            time.sleep(0.02)
        if self.waiting:
            log.warning("no photo came back for %s", ", ".join(sorted(self.waiting)))
            self.waiting.clear()

    def shows(self, poi_id: str, min_q: float = GOOD_PHOTO_Q) -> bool:
        """Whether a photo of this camera shows the POI at least this well (a far, incidental view of
        it does not count as having photographed it)."""
        return self.best_q.get(poi_id, 0.0) >= min_q
