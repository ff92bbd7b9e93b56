"""``scripts/warp_aot_cache.py`` builds Warp's CUDA kernel cache on a CPU machine: it records each
launched module at the block size of each launch, writes a CUBIN + meta file where
``Module.load`` on a GPU looks for them (``<cache>/<module id>/<module id>.sm90.cubin``), and
names the modules of a device log that the cache lacks."""

from __future__ import annotations

import sys
from pathlib import Path

import warp as wp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from scripts.warp_aot_cache import check_against, compile_for_cuda, record_launches  # noqa: E402


@wp.kernel(module="unique")
def _aot_probe_kernel(x: wp.array(dtype=float)):
    i = wp.tid()
    x[i] = x[i] * 2.0


def test_records_launch_and_default_block_sizes_and_writes_the_cache_layout(tmp_path, monkeypatch):
    wp.init()
    launch, launch_tiled = wp.launch, wp.launch_tiled
    monkeypatch.setattr(wp, "launch", launch)  # restored after the test
    monkeypatch.setattr(wp, "launch_tiled", launch_tiled)
    seen = record_launches()
    x = wp.ones(4, dtype=float, device="cpu")
    wp.launch(_aot_probe_kernel, dim=4, inputs=[x], device="cpu", block_dim=64)
    assert x.numpy().tolist() == [2.0] * 4  # the wrapped launch still runs the kernel
    module = _aot_probe_kernel.module
    wp.launch(_aot_probe_kernel, dim=4, inputs=[x], device="cpu")  # the module's default block size
    assert set(seen) == {(module.name, 64), (module.name, int(module.options["block_dim"]))}

    rows = compile_for_cuda({(module.name, 64): module}, 90, tmp_path)
    (row,) = rows
    ident = module.get_module_identifier(block_dim=64)
    assert row["id"] == ident and row["compiled"]
    assert (tmp_path / ident / f"{ident}.sm90.cubin").stat().st_size > 0
    assert (tmp_path / ident / f"{ident}.meta").is_file()
    assert ident != module.get_module_identifier(block_dim=256)  # the block size is in the hash

    name, h = ident.removeprefix("wp_").rsplit("_", 1)
    log = tmp_path / "train.log"
    log.write_text(f"Module {name} {h} load on device 'cuda:0' took 3.1 ms  (compiled)\n"
                   "Module mujoco_warp._src.smooth 6847a03 load on device 'cuda:0' took 9.1 ms  (compiled)\n"
                   f"Module {name} 1234567 load on device 'cpu' took 0.1 ms  (cached)\n")  # fmt: skip
    assert check_against(log, tmp_path) == 1  # smooth is missing; the cpu line does not count
