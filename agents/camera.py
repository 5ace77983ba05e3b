"""The photographer's camera: trigger shots, collect the photos, queue the useful ones for the GCS.

In the simulator a shot is a CaptureRequest on `sim/camera/<id>/capture` and the world answers a
PhotoRecord on `sim/camera/<id>/photo`; a real camera driver would fill the same records. Triggers
never block, so shots can be taken while the drone flies through a capture window. Every photo
that shows a POI goes into the GCS link's outbox and stays there until the GCS acknowledges it.
What the photos show is the core's business (agents/core/photos.py); this is the I/O.
"""

from __future__ import annotations

import logging

from agents.node import AgentContext
from protocol import keys, topics
from protocol.messages import CaptureRequest, PhotoRecord

log = logging.getLogger(__name__)


class Camera:
    def __init__(self, ctx: AgentContext) -> None:
        self.ctx = ctx
        self._inbox = ctx.bus.subscribe(keys.camera_photo(ctx.bus.ns, ctx.drone_id), PhotoRecord, capacity=128)
        self._asked: set[str] = set()

    def trigger(self, photo_id: str) -> None:
        ctx = self.ctx
        self._asked.add(photo_id)
        ctx.bus.publish(
            keys.camera_capture(ctx.bus.ns, ctx.drone_id),
            CaptureRequest(t_s=ctx.clock.now_s(), drone_id=ctx.drone_id, photo_id=photo_id),
        )

    def poll(self) -> list[PhotoRecord]:
        """Photos of our shots that arrived since the last poll (the useful ones are queued for the GCS)."""
        got = []
        for _key, photo in self._inbox.drain():
            if photo.photo_id not in self._asked:
                continue
            self._asked.discard(photo.photo_id)
            if photo.pois:
                self.ctx.link.queue(topics.PHOTO, photo.photo_id, photo)
            got.append(photo)
        return got
