"""``benchmark.backend`` in the real Snakemake DAG: the evaluate jobs' shell line carries it (the
default ``sapien`` too), and a backend the schema does not know stops the run before any job."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from snakemake.api import SnakemakeApi
from snakemake.settings.types import ConfigSettings, DAGSettings, OutputSettings, ResourceSettings

REPO = Path(__file__).resolve().parents[2]


def _evaluate_jobs(tmp_path: Path, device: str = "cpu", **benchmark) -> list:
    tmp_path.mkdir(parents=True, exist_ok=True)
    cfg = yaml.safe_load((REPO / "config" / "ci.yaml").read_text())
    cfg["workdir"] = str(tmp_path / "work")
    cfg["kernel_cache"] = str(tmp_path / "work" / "cache")
    cfg["device"] = device
    cfg["benchmark"].update(benchmark)
    overlay = tmp_path / "overlay.yaml"
    overlay.write_text(yaml.safe_dump(cfg))
    with SnakemakeApi(OutputSettings(quiet=None, dryrun=True)) as api:
        wf = api.workflow(resource_settings=ResourceSettings(cores=2),
                          config_settings=ConfigSettings(configfiles=[overlay]),
                          snakefile=REPO / "Snakefile", workdir=tmp_path)
        dag = wf.dag(DAGSettings(targets={"benchmark"}))
        dag.execute_workflow(executor="dryrun")
        return [j for j in dag.workflow_api._workflow.dag.jobs if j.rule.name == "benchmark_evaluate"]


def _evaluate_shells(tmp_path: Path, **benchmark) -> list[str]:
    return [j.shellcmd for j in _evaluate_jobs(tmp_path, **benchmark)]


def test_the_evaluate_jobs_carry_the_backend(tmp_path):
    default = _evaluate_shells(tmp_path / "default")
    assert default and all("--backend sapien" in s for s in default)
    mjwarp = _evaluate_shells(tmp_path / "mjwarp", backend="mjwarp")
    assert len(mjwarp) == len(default) and all("--backend mjwarp" in s for s in mjwarp)


def test_an_unknown_backend_stops_the_run(tmp_path):
    with pytest.raises(Exception) as e:
        _evaluate_shells(tmp_path, backend="bullet")
    text = str(e.value) + repr(e.value.__cause__)
    assert "benchmark.backend: 'bullet' is not one of ['sapien', 'mujoco', 'mjwarp']" in text, text


def test_mjwarp_evaluate_jobs_take_a_gpu_on_a_cuda_config(tmp_path):
    cuda = _evaluate_jobs(tmp_path / "cuda", device="cuda", backend="mjwarp")
    assert cuda and all(j.resources.get("gpu") == 1 for j in cuda)
    for name, kw in (("cpu", {"backend": "mjwarp"}), ("sapien", {"device": "cuda", "backend": "sapien"})):
        assert all(not j.resources.get("gpu") for j in _evaluate_jobs(tmp_path / name, **kw))
