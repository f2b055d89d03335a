"""Object specifications: what a scene is built from, independent of where models come from."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class ObjectSpec:
    """One loadable object model.

    urdf: path of the URDF file (absolute, or relative to the object set's root).
    category: label of the object's category, None where unknown (random shapes).
    instance_id: unique id of this instance within its object set, e.g. "coffee_mug_3".
    scale: uniform scale applied at load time (1.0 = the model's own size, metres).
    source: the object set it came from ("synthetic", "urdf_dir:<name>", ...).
    """

    urdf: str
    category: str | None
    instance_id: str
    scale: float = 1.0
    source: str = "synthetic"

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ObjectSpec:
        return cls(**d)
