"""glam.json: the GLaM settings of a model directory (docs/glam-model.md, "Model directory")."""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path


# Kinds of version-2 map tokens (0 surface, 1 frontier), and the most levels a model may have.
TOKEN_KINDS = 2
MAX_LEVELS = 16
# How a version-2 sample's history steps are filled (the engine's tokens::lod::HistoryLayout).
HISTORY_LAYOUTS = ("full", "now-plus-local")


@dataclass
class GlamConfig:
    d_f: int
    n: int
    h: int
    f: int
    q: int
    d_w: int
    d_a: int
    s_x: float
    s_y: float
    lambda_v: float
    lambda_w: float
    token_size: float
    max_abs_coord: int
    mrope_section: list[int] | None = None
    token_order_version: int = 1
    levels: int | None = None
    history_layout: str | None = None  # version 2: "full" (the default) or "now-plus-local"

    def __post_init__(self):
        for name in ("d_f", "n", "h", "f", "q", "d_w", "d_a", "max_abs_coord"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"glam.json: {name} must be a positive integer, found {v!r}")
        for name in ("s_x", "s_y", "token_size"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not v > 0:
                raise ValueError(f"glam.json: {name} must be a positive number, found {v!r}")
            setattr(self, name, float(v))
        for name in ("lambda_v", "lambda_w"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0:
                raise ValueError(f"glam.json: {name} must be a number >= 0, found {v!r}")
            setattr(self, name, float(v))
        if self.mrope_section is not None:
            ms = list(self.mrope_section)
            if len(ms) != 3 or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in ms):
                raise ValueError(f"glam.json: mrope_section must be three integers >= 0, found {self.mrope_section!r}")
            self.mrope_section = ms
        if self.token_order_version == 1:
            if self.levels is not None:
                raise ValueError("glam.json: levels is for token_order_version 2; version 1 has none")
            if self.history_layout is not None:
                raise ValueError("glam.json: history_layout is for token_order_version 2; version 1 has none")
        elif self.token_order_version == 2:
            if self.history_layout not in (None, *HISTORY_LAYOUTS):
                raise ValueError(f"glam.json: history_layout must be one of {HISTORY_LAYOUTS}, found {self.history_layout!r}")
            if not isinstance(self.levels, int) or isinstance(self.levels, bool) or not 0 <= self.levels <= MAX_LEVELS:
                raise ValueError(f"glam.json: token_order_version 2 needs levels 0..={MAX_LEVELS}, found {self.levels!r}")
        else:
            raise ValueError(f"glam.json: token_order_version {self.token_order_version!r} is not supported (1 or 2)")

    @property
    def cell_channels(self) -> int:
        """The one-hot channels map_in takes after a token's feature: level (levels + 1) and kind
        (TOKEN_KINDS) in version 2, none in version 1."""
        return 0 if self.levels is None else self.levels + 1 + TOKEN_KINDS

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        for name in ("levels", "history_layout"):  # version 1's glam.json, as it always was
            if d[name] is None:
                del d[name]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "GlamConfig":
        if "voxel_size" in d and "token_size" not in d:  # the name before tokens had their own
            d = {("token_size" if k == "voxel_size" else k): v for k, v in d.items()}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f"glam.json: unknown field(s) {unknown}")
        required = {f.name for f in dataclasses.fields(cls)
                    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
        missing = sorted(required - set(d))
        if missing:
            raise ValueError(f"glam.json: missing field(s) {missing}")
        return cls(**d)

    @classmethod
    def load(cls, path: str | Path) -> "GlamConfig":
        path = Path(path)
        if path.is_dir():
            path = path / "glam.json"
        with open(path) as fh:
            return cls.from_dict(json.load(fh))

    def save(self, path: str | Path) -> None:
        path = Path(path)
        if path.is_dir():
            path = path / "glam.json"
        with open(path, "w") as fh:
            json.dump(self.to_dict(), fh, indent=2)
            fh.write("\n")
