"""A pygame window that shows rendered frames: ``render_mode="human"``.

pygame is imported only when a window is opened (the ``render`` extra), so
headless training never needs a display. With ``SDL_VIDEODRIVER=dummy`` the
window works without one (tests do that).
"""

from __future__ import annotations

import numpy as np


class PygameViewer:
    """Blits (H, W, 3) uint8 frames into a window at up to ``fps`` frames per second."""

    def __init__(self, title: str = "ubot-soccer", fps: float = 10.0) -> None:
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError("render_mode='human' needs pygame: pip install -e '.[render]'") \
                from exc
        self._pygame = pygame
        self.title = title
        self.fps = fps
        self._window = None
        self._clock = None
        self.closed = False

    def show(self, frame: np.ndarray) -> None:
        pygame = self._pygame
        h, w = frame.shape[:2]
        if self._window is None:
            pygame.init()
            pygame.display.set_caption(self.title)
            self._window = pygame.display.set_mode((w, h))
            self._clock = pygame.time.Clock()
        for event in pygame.event.get():
            if event.type == pygame.QUIT:
                self.close()
                return
        surface = pygame.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self._window.blit(surface, (0, 0))
        pygame.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        if self._window is not None:
            self._pygame.display.quit()
            self._window = None
        self.closed = True
