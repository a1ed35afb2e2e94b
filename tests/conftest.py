import os

# Headless rendering for render_mode="human" (pygame's dummy video driver).
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
