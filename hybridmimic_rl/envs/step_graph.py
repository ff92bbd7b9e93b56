"""The whole policy step as one CUDA graph: capture once, replay every step.

An eager env step is about 520 (BeyondMimic) / 620 (HybridMimic) small torch launches around the
physics graph (``bench/op_count.py``); at 8192 envs the GPU finishes most of them faster than
Python issues them, so the step is bound by the host. :class:`StepGraph` captures
``MimicEnv._step_core`` — action scaling, the 10 substeps of controller + physics (recorded
inline through ``WarpBackend.external_capture``), reference, terminations, rewards, masked
resets, pushes, observations — with ``torch.cuda.graph`` and replays it.

What makes a captured step equal to an eager one:

* every piece of state the step reads was written by an earlier step *in place* (persistent
  buffers: ``phase_s``, ``episode_length_buf``, ``ref_contact``, ``ref_joint_pos``, ``ref_xdot``, the history,
  the sampler's failure counts, the controller and simulator arrays); tensors the step *creates* (the
  reference, rewards, observations) live in the graph's private memory pool and are rewritten by
  every replay — ``MimicEnv`` hands out copies of them (``_outputs``);
* no host synchronisation and no Python-side state inside the core (the health check, the
  episode statistics read and the step counter run outside, in ``MimicEnv.step``);
* random numbers come from the env's generator, registered with the graph, so every replay
  draws fresh numbers (Philox offsets advance per replay as they do per eager step).

The first ``warmup`` steps run eagerly on the capture stream (loads kernels, fills the caching
allocator, builds cuBLAS handles), then the step is captured and replayed. Capture failures raise
with the name of the switch to step eagerly (``cuda_graph=false``); nothing falls back silently.
"""

from __future__ import annotations

import torch


class StepGraph:
    """Replays ``env._step_core(actions)`` as one CUDA graph; ``actions`` go through a static buffer."""

    def __init__(self, env, warmup: int = 2) -> None:
        if env.device.type != "cuda" or not hasattr(env.sim, "external_capture"):
            raise ValueError(f"StepGraph needs the warp backend on cuda, got {env.sim.name} on {env.device}")
        self.env = env
        self.warmup = int(warmup)
        self.actions = torch.zeros(env.num_envs, env.num_actions, device=env.device)
        self.stream = torch.cuda.Stream(device=env.device)
        env.sim.warp_stream(self.stream)  # the backend's Warp handle of it, made before any capture
        self.graph: torch.cuda.CUDAGraph | None = None

    def __call__(self, actions: torch.Tensor) -> None:
        """One env step on ``actions (N, A)`` (already checked by the env)."""
        self.actions.copy_(actions)
        if self.graph is None and self.warmup > 0:
            self.warmup -= 1
            self._on_stream(lambda: self.env._step_core(self.actions))
            return
        if self.graph is None:
            self.graph = self._capture()
        self.graph.replay()

    def _on_stream(self, fn) -> None:
        cur = torch.cuda.current_stream(self.env.device)
        self.stream.wait_stream(cur)
        with torch.cuda.stream(self.stream):
            fn()
        cur.wait_stream(self.stream)

    def _capture(self) -> torch.cuda.CUDAGraph:
        env = self.env
        g = torch.cuda.CUDAGraph()
        if not hasattr(g, "register_generator_state"):
            raise RuntimeError(
                f"MimicEnv: torch {torch.__version__} cannot register a custom generator with a CUDA graph "
                "(needs torch >= 2.5); set cuda_graph=False (train.py: env.cuda_graph=false) to step eagerly"
            )
        g.register_generator_state(env.gen)

        def record() -> None:
            with torch.cuda.graph(g, stream=self.stream, capture_error_mode="thread_local"):
                with env.sim.external_capture():
                    env._step_core(self.actions)

        try:
            self._on_stream(record)
        except Exception as err:
            raise RuntimeError(
                f"MimicEnv: capturing the env step as a CUDA graph failed ({type(err).__name__}: {err}); "
                "set cuda_graph=False (`python train.py task=... env.cuda_graph=false`) to step eagerly"
            ) from err
        return g
