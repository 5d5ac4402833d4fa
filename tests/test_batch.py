import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import hinfpi
from hinfpi.batch import file_names, read_plants
from hinfpi.cli import main
from hinfpi.errors import ArgumentError, ArgumentTypeError

# The CSTR over operating points: gain and delay vary.
FAMILY = [
    hinfpi.Plant.sopdt(k, 13.515, 6.241, L) for k, L in [(1.1, 4.0), (1.308, 4.896), (1.5, 6)]
]
KW = {"settling_time": 120, "n": 3}


def _records(cats):
    return [c.to_records() for c in cats]


def test_process_pool_gives_identical_results():
    serial = hinfpi.design_many(FAMILY, **KW)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(2, mp_context=ctx) as pool:
        parallel = hinfpi.design_many(FAMILY, executor=pool, **KW)
    assert _records(parallel) == _records(serial)
    for a, b in zip(parallel, serial, strict=True):
        np.testing.assert_array_equal(a.best.reference.y, b.best.reference.y)


def test_thread_pool_and_order():
    with ThreadPoolExecutor(2) as pool:
        cats = hinfpi.design_many(FAMILY, executor=pool, **KW)
    assert [c.plant for c in cats] == FAMILY
    assert _records(cats) == _records(hinfpi.design_many(FAMILY, **KW))


def test_design_many_errors():
    with pytest.raises(ArgumentTypeError, match=r"plants\[1\]"):
        hinfpi.design_many([FAMILY[0], "G"], **KW)
    with pytest.raises(ArgumentTypeError, match="executor"):
        hinfpi.design_many(FAMILY, executor="pool", **KW)


def test_read_plants_csv_and_json(tmp_path):
    csv_file = tmp_path / "p.csv"
    csv_file.write_text("name,num,den,delay\na,1.308,84.347 19.756 1,4.896\n,2,1 1,\n")
    (a, pa), (b, pb) = read_plants(csv_file)
    assert a == "a" and pa == hinfpi.Plant([1.308], [84.347, 19.756, 1], 4.896)
    assert b == "P2" and pb == hinfpi.Plant([2], [1, 1])
    js = tmp_path / "p.json"
    js.write_text(json.dumps([{"name": "x", "num": [1], "den": [2, 1], "delay": 0.5}]))
    assert read_plants(js) == [("x", hinfpi.Plant([1], [2, 1], 0.5))]
    bad = tmp_path / "bad.csv"
    bad.write_text("name,num\na,1\n")
    with pytest.raises(ArgumentError, match="den"):
        read_plants(bad)
    with pytest.raises(ArgumentError, match="file"):
        read_plants(tmp_path / "missing.csv")


def test_batch_cli(tmp_path, capsys):
    src = tmp_path / "plants.csv"
    src.write_text("name,num,den,delay\nlow,1.1,84.3 19.7 1,4.0\nhigh,1.5,84.3 19.7 1,6.0\n")
    out = tmp_path / "out"
    assert (
        main(
            [
                "batch",
                str(src),
                "--settling-time",
                "120",
                "--n",
                "3",
                "--jobs",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    rows = (out / "summary.csv").read_text().splitlines()
    assert rows[0].startswith("plant,") and len(rows) == 3
    data = json.loads((out / "high.json").read_text())
    ref = hinfpi.catalogue(hinfpi.Plant([1.5], [84.3, 19.7, 1], 6.0), settling_time=120, n=3)
    assert data["candidates"] == ref.to_records()
    # The best controller in ideal form too: Ti = kp/ki.
    import csv

    best = next(csv.DictReader(rows))
    assert float(best["Kc"]) == float(best["kp"])
    assert float(best["Ti_s"]) == pytest.approx(float(best["kp"]) / float(best["ki"]), rel=1e-12)


def test_dask_distributed_executor():
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        cats = hinfpi.design_many(FAMILY[:2], executor=client.get_executor(), **KW)
    assert _records(cats) == _records(hinfpi.design_many(FAMILY[:2], **KW))


def test_plants_pickle_through_fresh_arrays():
    import pickle

    p = FAMILY[1]
    q = pickle.loads(pickle.dumps(p, protocol=5))
    assert q == p and q.num.flags.c_contiguous and q.num.flags.aligned


def test_file_names_are_safe_and_distinct():
    names = ["../x", "/abs/x", "a", "a", "A", "", ".hidden", "a b/c", "..", "réacteur 2", "a-2"]
    stems = file_names(names)
    assert stems == [
        "x",
        "abs-x",
        "a",
        "a-2",
        "A-3",
        "plant",
        "hidden",
        "a-b-c",
        "plant-2",
        "réacteur-2",
        "a-2-2",
    ]
    assert len({t.lower() for t in stems}) == len(stems)
    for t in stems:
        assert "/" not in t and "\\" not in t and not t.startswith(".")
    assert len(file_names(["n" * 1000])[0]) == 100


@pytest.mark.parametrize(
    "text,word",
    [
        ("name,num,den,delay\na,1,1 1,abc\n", "delay"),
        ("name,num,den,delay\na,1,1 1,1\nb,1,1 q,0\n", "plant 2: den"),
        ("name,num,den,delay\na,1,1 1,-2\n", "plant 1: delay"),
    ],
)
def test_read_plants_names_the_bad_field(tmp_path, text, word):
    src = tmp_path / "p.csv"
    src.write_text(text)
    with pytest.raises(ArgumentError, match=f"^file: .*{word}"):
        read_plants(src)


def test_read_plants_json_bad_fields(tmp_path):
    src = tmp_path / "p.json"
    src.write_text(json.dumps([{"num": [1], "den": [1, 1], "delay": [1, 2]}]))
    with pytest.raises(ArgumentError, match="^file: plant 1: delay"):
        read_plants(src)
    src.write_text(json.dumps([{"num": ["a"], "den": [1, 1]}]))
    with pytest.raises(ArgumentTypeError, match="^file: plant 1: num"):
        read_plants(src)


def test_batch_cli_keeps_every_file_inside_out(tmp_path, capsys):
    src = tmp_path / "plants.csv"
    # Delay-free plants told apart by their gain: quick to design.
    src.write_text("name,num,den,delay\n../x,1,1 1,0\n/abs/x,2,1 1,0\na,3,1 1,0\na,4,1 1,0\n")
    out = tmp_path / "deep" / "out"
    argv = ["batch", str(src), "--sigma", "0.5", "--n", "1", "--jobs", "1", "--out", str(out)]
    assert main(argv) == 0
    written = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.json"))
    assert written == [f"deep/out/{n}.json" for n in ("a-2", "a", "abs-x", "x")]
    gains = {
        n: json.loads((out / f"{n}.json").read_text())["plant"]["num"]
        for n in ("x", "abs-x", "a", "a-2")
    }
    assert gains == {"x": [1.0], "abs-x": [2.0], "a": [3.0], "a-2": [4.0]}
    rows = (out / "summary.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["../x", "/abs/x", "a", "a"]
