"""What a photographer's core knows of its photos: the shots still unanswered, and the best
quality each POI was seen at (pure; the camera driver forwards the photo records)."""

from __future__ import annotations

import logging

from protocol.messages import GOOD_PHOTO_Q, PhotoRecord

log = logging.getLogger(__name__)

ANSWER_TIMEOUT_S = 2.0  # [s] of sim time a shot may take to come back before it is given up


class PhotoBook:
    def __init__(self) -> None:
        self.waiting: dict[str, float] = {}  # photo id -> sim time of the shot
        self.best_q: dict[str, float] = {}  # poi id -> best quality this camera has seen

    def shot(self, photo_id: str, now_s: float) -> None:
        self.waiting[photo_id] = now_s

    def on_photo(self, photo: PhotoRecord) -> None:
        if self.waiting.pop(photo.photo_id, None) is None:
            return  # not one of ours, or given up on
        for p in photo.pois:
            self.best_q[p.poi_id] = max(self.best_q.get(p.poi_id, 0.0), p.q)

    def answered(self, now_s: float) -> bool:
        """Whether every shot came back (those older than ANSWER_TIMEOUT_S are given up on)."""
        late = [pid for pid, t in self.waiting.items() if now_s - t > ANSWER_TIMEOUT_S]
        if late:
            log.warning("no photo came back for %s", ", ".join(sorted(late)))
            for pid in late:
                del self.waiting[pid]
        return not self.waiting

    def shows(self, poi_id: str, min_q: float = GOOD_PHOTO_Q) -> bool:
        """Whether a photo shows the POI at least this well (a far, incidental view of it does
        not count as having photographed it)."""
        return self.best_q.get(poi_id, 0.0) >= min_q


class AwaitAnswers:
    """A step: over once every photo taken has come back (or was given up on)."""

    def __init__(self, photos: PhotoBook) -> None:
        self.photos = photos

    def tick(self, now_s: float, pose: object) -> bool:
        return self.photos.answered(now_s)
