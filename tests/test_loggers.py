"""``fit(logger=...)`` and ``fit(verbose=1)``: the records reach the console table, Weights &
Biases (offline) and MLflow (a SQLite store in tmp_path), each generation at its step, with the
run's config. The W&B and MLflow tests skip where the package is not installed."""

import json
import struct
import time

import numpy as np
import pytest

from evoes import MaxVar, Trainer
from evoes.outputs.loggers import ConsoleTable, Logger, table


def trainer():
    return Trainer(MaxVar(population_size=4), "Pendulum-v1", horizon=5, workers=0)


class Kept(Logger):
    def __init__(self):
        self.calls = []

    def start(self, run, history):
        self.calls.append(("start", run, list(history)))

    def write(self, record):
        self.calls.append(("write", dict(record)))

    def close(self):
        self.calls.append(("close",))


def test_a_logger_of_your_own_gets_the_config_then_each_record_then_close():
    kept = Kept()
    t = trainer()
    history = t.fit(2, progress=False, logger=kept)
    assert [c[0] for c in kept.calls] == ["start", "write", "write", "close"]
    run = kept.calls[0][1]
    assert run["strategy"]["name"] == "maxvar" and run["env"]["id"] == "Pendulum-v1" and run["generations"] == 2
    assert [c[1] for c in kept.calls[1:3]] == history
    t.fit(1, progress=False, logger=[kept])
    assert kept.calls[4][0] == "start" and kept.calls[4][2] == history[:2]  # a later fit starts from the history


def test_a_logger_is_closed_when_a_generation_raises():
    kept = Kept()

    def fail(trainer, record):
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        trainer().fit(2, progress=False, logger=kept, callback=fail)
    assert kept.calls[-1] == ("close",)


def test_bad_logger_and_verbose_are_refused_before_training():
    t = trainer()
    with pytest.raises(TypeError, match=r"logger\[1\] must be an evoes.outputs.metrics.Logger"):
        t.fit(1, progress=False, logger=[Kept(), print])
    with pytest.raises(ValueError, match="verbose must be 0 .* or 1"):
        t.fit(1, progress=False, verbose=2)
    assert t.generation == 0


def test_verbose_prints_a_table_per_generation_as_sb3(capsys):
    history = trainer().fit(2, progress=False, verbose=1)
    out = capsys.readouterr().out
    tables = [block for block in out.split("\n-") if "| generation" in block]
    assert len(tables) == 2
    assert f"| fitness_max         | {history[1]['fitness_max']:.3g}" in out
    assert "| bc_std/" in out and "|     0 " in out


def test_the_table_spreads_short_lists_and_averages_long_ones():
    record = {
        "generation": 3,
        "fitness_max": 1.23456,
        "bc_std": list(range(17)),
        "bc_mean": [0.5, 1.5],
        "eval/return_mean": 2.0,
        "components": [{"count": 1}],
        "stopped_by": None,
    }
    text = table(record)
    lines = text.splitlines()
    assert lines[0] == lines[-1] == "-" * len(lines[1]) and all(len(line) == len(lines[0]) for line in lines)
    assert "| bc_std/" in text and "mean" in text and " 8 " in text  # the mean of 0..16
    assert "| bc_mean/" in text and "0.5" in text and "1.5" in text
    assert "| eval/" in text and "return_mean" in text and "components" not in text
    printed = []
    ConsoleTable(printed.append).write(record)
    assert printed == [text]


def wandb_records(path, block=32768):
    """The protobuf records of a W&B ``.wandb`` file (LevelDB log framing after a 7-byte header),
    up to the last one written whole."""
    from wandb.proto import wandb_internal_pb2

    data, pos, pending = open(path, "rb").read(), 7, b""
    while pos + 7 <= len(data):
        room = block - pos % block
        if room < 7:
            pos += room
            continue
        _, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        if pos + 7 + length > len(data):
            return  # a record still being written
        pending += data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):  # a whole record, or the last piece of one
            record = wandb_internal_pb2.Record()
            record.ParseFromString(pending)
            pending = b""
            yield record


def test_weights_and_biases_offline_gets_the_config_and_every_generation(tmp_path, monkeypatch):
    pytest.importorskip("wandb", reason="wandb is not installed (pip install 'evoes[wandb]')")
    from evoes.outputs.loggers import WandbLogger

    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    history = trainer().fit(2, progress=False, logger=WandbLogger("evoes-test", dir=str(tmp_path)))
    (path,) = tmp_path.glob("wandb/offline-run-*/run-*.wandb")
    deadline = time.monotonic() + 60
    records = list(wandb_records(path))
    while "exit" not in [r.WhichOneof("record_type") for r in records] and time.monotonic() < deadline:
        time.sleep(0.2)  # wandb-core may write the file's last records just after finish() returns
        records = list(wandb_records(path))
    histories = [r.history for r in records if r.WhichOneof("record_type") == "history"]
    assert [h.step.num for h in histories] == [0, 1], [r.WhichOneof("record_type") for r in records]
    steps = [{item.key or "/".join(item.nested_key): json.loads(item.value_json) for item in h.item} for h in histories]
    for logged, record in zip(steps, history):
        assert logged["fitness_max"] == pytest.approx(record["fitness_max"]) and logged["bc_std/2"] == pytest.approx(
            record["bc_std"][2]
        )
    (run,) = [r.run for r in records if r.WhichOneof("record_type") == "run"]
    config = {item.key: json.loads(item.value_json) for item in run.config.update}
    assert config["strategy"]["name"] == "maxvar" and config["env"]["id"] == "Pendulum-v1" and config["horizon"] == 5


def test_mlflow_gets_the_config_as_params_and_each_generation_as_a_step(tmp_path):
    mlflow = pytest.importorskip("mlflow", reason="mlflow is not installed (pip install 'evoes[mlflow]')")
    from evoes.outputs.loggers import MLflowLogger

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    history = trainer().fit(2, progress=False, logger=MLflowLogger("evoes-test", tracking_uri=uri, run_name="first"))
    client = mlflow.tracking.MlflowClient(tracking_uri=uri)
    (run,) = client.search_runs([client.get_experiment_by_name("evoes-test").experiment_id])
    assert run.info.status == "FINISHED" and run.info.run_name == "first"
    assert run.data.params["strategy/name"] == "maxvar" and run.data.params["horizon"] == "5"
    logged = client.get_metric_history(run.info.run_id, "fitness_max")
    assert [m.step for m in logged] == [r["generation"] for r in history]
    assert [m.value for m in logged] == pytest.approx([r["fitness_max"] for r in history])
    assert np.isclose(run.data.metrics["bc_std/1"], history[-1]["bc_std"][1])


@pytest.mark.parametrize("name, module", [("WandbLogger", "wandb"), ("MLflowLogger", "mlflow")])
def test_a_logger_whose_package_is_missing_says_how_to_install_it_when_made(monkeypatch, name, module):
    import sys

    from evoes.outputs import loggers

    monkeypatch.setitem(sys.modules, module, None)  # import raises ImportError, as when not installed
    with pytest.raises(ImportError, match=rf"{module} is not installed: pip install 'evoes\[{module}\]'"):
        getattr(loggers, name)()
