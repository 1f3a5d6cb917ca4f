"""How fast and how well to send: the frame rate and JPEG quality follow the receiver's reports.

Each report says how many frames arrived since the previous one. When fewer arrive than were sent (the
link drops them: its queue is full) or none arrive, rate and quality are halved / lowered at once; when
all arrive they climb back step by step to what was configured (additive increase, multiplicative
decrease, as TCP does with its window).
"""

from __future__ import annotations

from dataclasses import dataclass

MIN_FPS = 1.0
MIN_QUALITY = 30
LOSS_TOLERATED = 0.2  # up to this share of frames may go missing before we back off


@dataclass
class AdaptiveRate:
    max_fps: float
    max_quality: int = 75
    fps: float = 0.0
    quality: int = 0

    def __post_init__(self) -> None:
        self.fps = self.fps or self.max_fps
        self.quality = self.quality or self.max_quality

    def report(self, sent: int, received: int) -> None:
        """Frames sent and received over the same interval (the receiver's report)."""
        if sent <= 0:
            return
        lost = max(0, sent - received) / sent
        if lost > LOSS_TOLERATED:
            self.fps = max(MIN_FPS, self.fps / 2)
            self.quality = max(MIN_QUALITY, self.quality - 15)
        elif lost == 0:
            self.fps = min(self.max_fps, self.fps + max(0.5, self.max_fps / 10))
            self.quality = min(self.max_quality, self.quality + 5)

    def congested(self) -> bool:
        return self.fps < self.max_fps or self.quality < self.max_quality

    def reset(self) -> None:
        self.fps, self.quality = self.max_fps, self.max_quality
