"""Where the library's mocap clips come from and how they are cut (read by ``scripts/make_mocap.py``).

Every clip is a CMU Graphics Lab Motion Capture Database trial in B. Hahne's "cgspeed"
Motionbuilder-friendly BVH conversion (120 fps), as stored in the public GitHub repository
una-dinosauria/cmu-mocap. Trials were chosen by the CMU description index
(``cmu-mocap-index-text.txt`` in that repository, path and commit in ``INDEX``). The BVH files
are read from ``../shared/mocap/cmu/`` (not in this repository; ``fetch`` says where to get
them). An entry may instead name an excerpt kept in ``data/mocap/cmu/`` (``excerpt``: which lines
of the original it holds; see that folder's README.md). Each clip's meta carries the source, the
licence terms (``LICENCE``) and the acknowledgement.

``start`` / ``end`` trim the action (seconds of the BVH file, its frame 1 = 0 s); ``time_scale``
is the retargeter's (:mod:`.retarget_timing`), ``slow`` a slow-down on top of it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

CMU_REPO = "una-dinosauria/cmu-mocap"
SHARED_COMMIT = "62ac0fb0ec43cff2bf66426928f4fa6682d4bbdc"  # folders NNN/NN_MM.bvh
DATA_COMMIT = "5d98bb6b62b4735d89ff5f53e96899de2b92d8b4"  # folders data/NNN/NN_MM.bvh
MB2_COMMIT = "1eb6cbdd0db2ae3f8ae76c8f39c9282b90ebe635"  # folders cmuconvert-mb2-*/NN/NN_MM.bvh
INDEX = {"repo": CMU_REPO, "path": "cmuconvert-mb2-35-39/cmu-mocap-index-text.txt", "commit": MB2_COMMIT}
ACKNOWLEDGEMENT = ("The data used in this project was obtained from mocap.cs.cmu.edu. "
                   "The database was created with funding from NSF EIA-0196217.")
LICENCE = ("CMU Graphics Lab Motion Capture Database terms (mocap.cs.cmu.edu): free for all uses; free "
           "for use in research projects; may be included in commercially-sold products, but not resold "
           "directly, even in converted form; publications acknowledge the database with the text in "
           "'acknowledgement'. BVH conversion: B. Hahne (cgspeed), same terms.")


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
    trial_frames: int  # action frames of the whole trial (the BVH's Frames: less the T-pose frame 0)
    start: float | None = None
    end: float | None = None
    time_scale: str = "auto"
    slow: float = 1.0  # slow-down on top of time_scale's factor (retarget_bvh(slow=)); 1: none
    excerpt: str = ""  # for a BVH kept in this repo: which lines of the original it holds
    note: str = ""

    @property
    def in_repo(self) -> bool:
        return bool(self.excerpt)

    def fetch(self) -> str:
        """Where the full BVH file is: ``repo@commit:path``."""
        return f"{CMU_REPO}@{self.commit[:8]}:{self.repo_path}"

    def provenance(self) -> dict:
        """The metadata written into the clip (JSON-serialisable): the source, its licence and
        the acknowledgement."""
        return {**asdict(self), "source_repo": CMU_REPO, "index": INDEX, "licence": LICENCE,
                "acknowledgement": ACKNOWLEDGEMENT}


SOURCES: tuple[MocapSource, ...] = (
    MocapSource("walk_cmu", "walk", "07_01", "walk", "07_01.bvh", "007/07_01.bvh", SHARED_COMMIT, 316,
                end=2.24,
                note="2.2 s of steady walking (it starts mid-stride), cut 0.06 s after the last touch-down: "
                     "the trial ends in single support with the CoM moving past the stance toe, which "
                     "no ZMP inside that foot can stop without the next step"),
    MocapSource("sidestep_cmu", "sidestep", "83_66", "short sidestep to right", "83_66.bvh",
                "083/83_66.bvh", SHARED_COMMIT, 672, start=2.8,
                note="0-2.8 s is standing still; from 2.8 s: the sidestep and the settle"),
    MocapSource("backstep_cmu", "backstep", "76_09", "walking backwards", "76_09.bvh",
                "cmuconvert-mb2-76-80/76/76_09.bvh", MB2_COMMIT, 1587,
                note="the whole trial: 4.3 s standing, then about 1 m of backward steps, standing"),
    MocapSource("kick_cmu", "kick", "10_06", "soccer - kick ball", "10_06.bvh", "010/10_06.bvh",
                SHARED_COMMIT, 572, start=1.0, end=3.5,
                note="run-up steps, a right-foot kick with a short leap off the left foot, the landing "
                     "step (the paper's kick is left-footed); cut before the crossed-leg steps after it, "
                     "which the T1's hip-roll range cannot make"),
    MocapSource("run_circle_cmu", "run_circle", "77_12", "careful run in circle", "77_12.bvh",
                "cmuconvert-mb2-76-80/77/77_12.bvh", MB2_COMMIT, 978, start=5.62, slow=2.1,
                note="from 5.62 s (BVH frame 675, a stance after the flight at 5.58 s): the last running "
                     "strides of the second lap, on its curve, with four short flights, the slow-down "
                     "to a stop, a turn on the spot and standing; Froude timing slowed 2.1x (the human "
                     "knees reach 1.43-1.48x the T1's speed limit at Froude timing); before 5.62 s: "
                     "the laps at up to 4.3 m/s (human), which at the T1's speeds the retargeter "
                     "does not balance"),
    MocapSource("jump_cmu", "jump", "16_07", "forward jump", "16_07.bvh", "016/16_07.bvh",
                SHARED_COMMIT, 422, start=1.2,
                note="0-1.2 s is standing still; from 1.2 s: crouch, one two-footed forward "
                     "jump (~1.2 m), landing, standing"),
    MocapSource("walk_to_squat_cmu", "walk_to_kneel", "139_06", "Poking Around On The Ground", "139_06.bvh",
                "cmuconvert-mb2-136-140/139/139_06.bvh", MB2_COMMIT, 1352, end=10.6,
                note="a few steps, then a deep squat held with several down/up phases (hips down 34 %), "
                     "cut at 10.6 s, held low in the last squat (the human hips at 0.09 m/s); after it "
                     "the subject stands up fast (hips 1.45 m/s) and lifts the right foot as the trial "
                     "ends, which the T1 at its joint-speed bound turned into a CoM falling faster than "
                     "g; the CMU stand-in for WalkToKneel, which no stored CMU trial has (no knee "
                     "touches the floor)"),
)


def source(name: str) -> MocapSource:
    """The source entry of a library mocap clip."""
    for s in SOURCES:
        if s.name == name:
            return s
    raise KeyError(f"no mocap source {name!r}; known: {', '.join(s.name for s in SOURCES)}")
