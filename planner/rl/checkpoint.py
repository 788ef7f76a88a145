"""Finding and reading a policy's files without torch: which files a POLICY argument names,
and its JSON metadata.

A policy is a ``.pt`` state dict (``torch.save``) with a ``.json`` of the same stem beside
it. Reading the metadata first (no torch import, a few milliseconds) lets a command refuse a
policy of the wrong maze size or profile before the seconds that loading torch takes, and lets
every failure name the file that is wrong and what is wrong with it.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.errors import PlannerError

FORMAT = "micromouse-rl-policy"
FORMAT_VERSION = 1
POLICY_DIR = Path(__file__).with_name("policies")
#: the architecture kind of planner.explore.learned's search policies (same file format)
SEARCH_ARCHITECTURE = "search-value-iteration-network"


class PolicyError(PlannerError, ValueError):
    """A policy that cannot be used: missing or unreadable file, wrong maze size or profile.
    ``path`` names the file it is about (``None`` when it is about no file)."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        super().__init__(message)
        self.path = path


@dataclass(frozen=True)
class PolicyMeta:
    """What travels with a policy's weights (the JSON beside the state dict)."""

    width: int
    height: int
    actions: tuple[str, ...]
    timing: str
    profile: str
    architecture: dict[str, Any]
    observation: tuple[tuple[str, int, int], ...]
    reproduce: str = ""
    training: dict[str, Any] = dataclasses.field(default_factory=dict)

    def as_json(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": FORMAT_VERSION, "width": self.width, "height": self.height,
                "actions": list(self.actions), "timing": self.timing, "profile": self.profile,
                "architecture": self.architecture,
                "observation": [{"name": n, "offset": o, "length": k} for n, o, k in self.observation],
                "reproduce": self.reproduce, "training": self.training}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "PolicyMeta":
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValueError("not a micromouse RL policy (format field)")
        return cls(int(data["width"]), int(data["height"]), tuple(data["actions"]), str(data["timing"]),
                   str(data["profile"]), dict(data["architecture"]),
                   tuple((f["name"], int(f["offset"]), int(f["length"])) for f in data["observation"]),
                   str(data.get("reproduce", "")), dict(data.get("training") or {}))


def shipped_names() -> list[str]:
    """The names of the policies shipped with the package (``general``)."""
    return sorted(p.stem for p in POLICY_DIR.glob("*.pt") if p.with_suffix(".json").is_file())


def policy_path(name_or_path: str | Path) -> Path:
    """A shipped policy's file by name (``general``), or the given path (.pt or .json)."""
    text = str(name_or_path)
    shipped = POLICY_DIR / f"{text}.pt"
    if "/" not in text and shipped.is_file():
        return shipped
    return Path(text).with_suffix(".pt")


def policy_files(policy: str | Path) -> tuple[Path, Path]:
    """(weights .pt, metadata .json) that ``policy`` names: a shipped name, the .pt file, its
    .json, or the path without a suffix. A file that exists is taken as given (whatever its
    suffix), so that what is wrong with it can be said; raises :class:`PolicyError` when
    ``policy`` names neither a shipped policy nor a file."""
    text = str(policy)
    shipped = POLICY_DIR / f"{text}.pt"
    if "/" not in text and shipped.is_file():
        return shipped, shipped.with_suffix(".json")
    given = Path(text)
    if given.is_dir():
        raise PolicyError(f"policy {text!r}: {text} is a folder, not a policy file "
                          "(a .pt state dict with its .json beside it)", path=text)
    if given.is_file():
        weights = given.with_suffix(".pt") if given.suffix.lower() == ".json" else given
        return weights, weights.with_suffix(".json")
    if given.suffix == "" and given.with_suffix(".pt").is_file():
        weights = given.with_suffix(".pt")
        return weights, weights.with_suffix(".json")
    names = ", ".join(shipped_names()) or "none"
    raise PolicyError(f"policy {text!r}: no such shipped policy or file (shipped policies: {names})", path=text)


def read_meta(policy: str | Path) -> tuple[Path, PolicyMeta]:
    """(weights path, metadata) of ``policy``, read without torch; every failure is one
    :class:`PolicyError` naming the file that is wrong and how."""
    weights, meta_path = policy_files(policy)
    try:
        with weights.open("rb") as handle:
            is_checkpoint = zipfile.is_zipfile(handle)
    except FileNotFoundError:
        raise PolicyError(f"{meta_path}: its weights {weights} are missing beside it "
                          "(a policy is a .pt state dict with its .json)", path=str(meta_path)) from None
    except OSError as error:
        raise PolicyError(f"{weights}: cannot be read: {error.strerror or error}", path=str(weights)) from None
    if not is_checkpoint:
        raise PolicyError(f"{weights}: not a policy checkpoint (a policy is the .pt state dict that "
                          "micromouse train writes, with its .json beside it)", path=str(weights))
    try:
        text = meta_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PolicyError(f"{weights}: its metadata {meta_path} is missing beside it "
                          "(a policy is a .pt state dict with its .json)", path=str(weights)) from None
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or str(error)
        raise PolicyError(f"{meta_path}: cannot be read: {reason}", path=str(meta_path)) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise PolicyError(f"{meta_path}:{error.lineno}:{error.colno}: not valid JSON: {error.msg}",
                          path=str(meta_path)) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise PolicyError(f"{meta_path}: not a policy's metadata (no \"format\": \"{FORMAT}\")",
                          path=str(meta_path))
    try:
        meta = PolicyMeta.from_json(data)
    except KeyError as error:
        raise PolicyError(f"{meta_path}: policy metadata without {error.args[0]!r}", path=str(meta_path)) from None
    except (TypeError, ValueError) as error:
        raise PolicyError(f"{meta_path}: bad policy metadata: {error}", path=str(meta_path)) from None
    if meta.architecture.get("kind") == SEARCH_ARCHITECTURE:  # same format, another job
        raise PolicyError(f"{weights}: a search policy (for explore or mms --strategy rl --policy), "
                          "not a route policy (a route policy is what micromouse train writes, "
                          "e.g. general)", path=str(weights))
    return weights, meta


def check_fits(policy: str | Path, meta: PolicyMeta, size: tuple[int, int], where: str | None = None) -> None:
    """Refuse a maze of another size than the policy's, in one line (before any heavy work)."""
    if size != (meta.width, meta.height):
        about = f" ({where})" if where else ""
        raise PolicyError(f"policy {str(policy)!r} was trained for {meta.width}x{meta.height} mazes, "
                          f"not {size[0]}x{size[1]}{about}", path=where)
