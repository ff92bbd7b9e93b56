"""Where the library's mocap clips come from and how they are cut (read by ``scripts/make_mocap.py``).

Every clip is a CMU Graphics Lab Motion Capture Database trial in B. Hahne's "cgspeed"
Motionbuilder-friendly BVH conversion (120 fps), as stored in the public GitHub repository
una-dinosauria/cmu-mocap. Trials were chosen by the CMU description index
(``cmu-mocap-index-text.txt`` in that repository, path and commit in ``INDEX``). Five BVH files
are read from ``../shared/mocap/cmu/`` (not in this repository; ``fetch`` says where to get
them); the others are excerpts kept in ``data/mocap/cmu/`` (see its README.md): the original
hierarchy, the T-pose frame and a contiguous run of frame lines, unchanged.

``start`` / ``end`` trim the action (seconds of the BVH file, its frame 1 = 0 s); ``time_scale``
is the retargeter's (:mod:`.retarget_timing`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

CMU_REPO = "una-dinosauria/cmu-mocap"
SHARED_COMMIT = "62ac0fb0ec43cff2bf66426928f4fa6682d4bbdc"  # folders NNN/NN_MM.bvh
DATA_COMMIT = "5d98bb6b62b4735d89ff5f53e96899de2b92d8b4"  # folders data/NNN/NN_MM.bvh
INDEX = {"repo": CMU_REPO, "path": "cmuconvert-mb2-35-39/cmu-mocap-index-text.txt",
         "commit": "1eb6cbdd0db2ae3f8ae76c8f39c9282b90ebe635"}
ACKNOWLEDGEMENT = ("The data used in this project was obtained from mocap.cs.cmu.edu. "
                   "The database was created with funding from NSF EIA-0196217.")


@dataclass(frozen=True)
class MocapSource:
    """One library mocap clip: its BVH source (provenance) and the retarget settings."""

    name: str  # library name (data/motions/mocap/<name>.npz)
    motion: str  # the paper's motion it stands for (the built-in clip of the same motion)
    trial: str  # CMU subject_trial
    description: str  # the CMU index's description of the trial
    bvh: str  # file name: in ../shared/mocap/cmu/ (shared) or data/mocap/cmu/ (excerpt)
    repo_path: str  # path of the full BVH in CMU_REPO
    commit: str
    start: float | None = None
    end: float | None = None
    time_scale: str = "auto"
    excerpt: str = ""  # for a BVH kept in this repo: which lines of the original it holds
    note: str = ""

    @property
    def in_repo(self) -> bool:
        return bool(self.excerpt)

    def fetch(self) -> str:
        """Where the full BVH file is: ``repo@commit:path``."""
        return f"{CMU_REPO}@{self.commit[:8]}:{self.repo_path}"

    def provenance(self) -> dict:
        """The metadata written into the clip (JSON-serialisable)."""
        return {**asdict(self), "source_repo": CMU_REPO, "index": INDEX, "acknowledgement": ACKNOWLEDGEMENT}


SOURCES: tuple[MocapSource, ...] = (
    MocapSource("walk_cmu", "walk", "07_01", "walk", "07_01.bvh", "007/07_01.bvh", SHARED_COMMIT,
                note="the whole trial: 2.6 s of steady walking (it starts mid-stride)"),
    MocapSource("sidestep_cmu", "sidestep", "83_66", "short sidestep to right", "83_66.bvh",
                "083/83_66.bvh", SHARED_COMMIT, start=2.8,
                note="0-2.8 s is standing still; from 2.8 s: the sidestep and the settle"),
    MocapSource("kick_cmu", "kick", "10_06", "soccer - kick ball", "10_06.bvh", "010/10_06.bvh",
                SHARED_COMMIT, start=1.0, end=4.6,
                note="run-up steps, a right-foot kick with a short leap off the left foot, "
                     "landing steps (the paper's kick is left-footed)"),
    MocapSource("backstep_cmu", "backstep", "76_11", "quick large steps backwards", "76_11_excerpt.bvh",
                "data/076/76_11.bvh", DATA_COMMIT,
                excerpt="frame lines 0 (T-pose) and 1, 3, ..., 293 of 514 (every second line, 60 fps): "
                        "the trial's first 2.44 s",
                note="0.4 s standing, then three quick backward steps (left, right, left), 1.5 m "
                     "back with a 0.15 m drift to the left; ends as the third step lands"),
    MocapSource("run_circle_cmu", "run_circle", "38_03", "run around in a circle", "38_03_excerpt.bvh",
                "data/038/38_03.bvh", DATA_COMMIT,
                excerpt="frame lines 0 (T-pose) and 1, 3, ..., 163 of 762 (every second line, 60 fps): "
                        "the trial's first 1.35 s",
                note="a jog at ~2 m/s (human) curving left by ~65 degrees: the first fifth of the "
                     "circle, with short flight phases (Froude timing)"),
    MocapSource("jump_cmu", "jump", "16_07", "forward jump", "16_07.bvh", "016/16_07.bvh",
                SHARED_COMMIT, start=1.2,
                note="0-1.2 s is standing still; from 1.2 s: crouch, one two-footed forward "
                     "jump (~1.2 m), landing, standing"),
)


def source(name: str) -> MocapSource:
    """The source entry of a library mocap clip."""
    for s in SOURCES:
        if s.name == name:
            return s
    raise KeyError(f"no mocap source {name!r}; known: {', '.join(s.name for s in SOURCES)}")
