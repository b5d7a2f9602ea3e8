import math
import warnings

import numpy as np
import pytest

from gridmap.engine import ReadingPolicy
from gridmap.engine.policy import Counts
from gridmap.errors import ParameterError
from gridmap.grid import GridSpec
from gridmap.models import base, build_model, ds
from gridmap.models.base import Param
from gridmap.models.report import report_defaults
from gridmap.readings import Readings
from tests.helpers import engine

# One reading from (0, 0) along +x, r = 2 m, aperture 0.4 rad. The grid's cell
# centres sit on the axis at x = 0.1 * col, so rho = 0.1 * col and phi = 0 on row 1.
GRID = GridSpec(-0.05, -0.15, 0.1, 3, 40)
ON_AXIS_ROW = 1


def one_reading(r=2.0, max_range=3.0, n=1):
    return Readings(
        t=np.arange(n, dtype=float),
        x=np.zeros(n),
        y=np.zeros(n),
        theta=np.zeros(n),
        range=np.full(n, r),
        fov=np.full(n, 0.4),
        max_range=np.full(n, max_range),
    )


def axis(model, layer="occ", policy="use", **kw):
    return engine(one_reading(**kw), GRID, model, policy).layers[layer][ON_AXIS_ROW]


def test_p1_regions():
    occ = axis(build_model("p1", "bayes", eps=0.1, delta=0.05))
    assert occ[10] == pytest.approx(0.1)  # free: rho 1.0 < r - delta
    assert occ[19] == pytest.approx(0.1)  # rho 1.9 < 1.95
    assert occ[20] == pytest.approx(0.9)  # echo band: |rho - r| <= delta
    assert occ[21] == 0.5  # beyond r + delta


def test_p2_is_scaled_by_f():
    occ = axis(build_model("p2", "bayes", eps=0.1, delta=0.15))
    # f = (|r - rho| / r + 1) / 2 on the axis.
    assert occ[10] == pytest.approx(0.5 - 0.75 * 0.4)  # free, f = 0.75
    assert occ[18] == pytest.approx(0.5 - 0.55 * 0.4)  # free, f = 0.55
    assert occ[19] == pytest.approx(0.5 + 0.525 * 0.4)  # band (1.9 >= 1.85), f = 0.525
    assert occ[20] == pytest.approx(0.5 + 0.5 * 0.4)  # band, f = 0.5
    assert occ[22] == 0.5


def test_p2_literal_as_typed():
    occ = axis(build_model("p2-literal", "bayes", eps=0.1, delta=0.15))
    assert occ[10] == pytest.approx(0.75 * 0.1)
    assert occ[20] == pytest.approx(0.5 * 0.9)  # below 0.5: the typed model cannot show walls


def test_off_axis_cell_and_outside_the_cone():
    model = build_model("p2", "bayes", eps=0.1, delta=0.15)
    layers = engine(one_reading(), GRID, model).layers["occ"]
    rho, phi = math.hypot(1.0, 0.1), math.atan2(0.1, 1.0)  # cell (row 2, col 10)
    f = (abs(2.0 - rho) / 2.0 + (0.2 - phi) / 0.2) / 2
    assert layers[2, 10] == pytest.approx(0.5 - f * 0.4)
    assert layers[2, 3] == 0.5  # phi = atan(0.1 / 0.3) = 0.32 > 0.2: outside the cone
    assert layers[0, 3] == 0.5


def test_fuzzy_product_and_min():
    product = build_model("fuzzy", "product", eps=0.8, delta=0.02)
    occ, ept = axis(product, "occ"), axis(product, "ept")
    assert ept[10] == pytest.approx(1 - 0.75 * 0.2) and occ[10] == 1.0  # free: g = f (1 - eps)
    assert occ[20] == pytest.approx(1 - 0.5 * 0.2) and ept[20] == 1.0  # echo band
    assert occ[25] == 1.0 and ept[25] == 1.0
    minimum = build_model("fuzzy", "min", eps=0.02, delta=0.02)
    assert axis(minimum, "ept")[10] == pytest.approx(1 - 0.75 * 0.98)
    uniform = build_model("p1", "min", eps=0.02, delta=0.02)
    assert axis(uniform, "ept")[10] == pytest.approx(0.02) and axis(uniform, "occ")[20] == pytest.approx(0.02)


def test_fusion_of_two_readings():
    bayes = axis(build_model("p1", "bayes", eps=0.1, delta=0.05), n=2)
    assert bayes[10] == pytest.approx(0.01 / (0.01 + 0.81))
    assert bayes[20] == pytest.approx(0.81 / (0.81 + 0.01))
    product = axis(build_model("fuzzy", "product", eps=0.8, delta=0.02), "ept", n=2)
    assert product[10] == pytest.approx(0.85**2)
    minimum = axis(build_model("fuzzy", "min", eps=0.02, delta=0.02), "ept", n=2)
    assert minimum[10] == pytest.approx(1 - 0.75 * 0.98)


def test_max_range_modes():
    p1 = build_model("p1", "bayes", delta=0.15)
    use = axis(p1, r=3.0, policy="use")
    skip_occ = axis(p1, r=3.0, policy="skip-occupied")
    skip = engine(one_reading(r=3.0), GRID, p1, "skip")
    assert use[29] == pytest.approx(0.9) and use[20] == pytest.approx(0.1)
    assert skip_occ[29] == 0.5 and skip_occ[20] == pytest.approx(0.1)
    assert skip.readings_used == 0 and skip.skipped_max_range == 1 and (skip.layers["occ"] == 0.5).all()
    assert use[30] == 0.5  # rho just over 3.0: nothing beyond max range, even inside r + delta
    cleared = engine(one_reading(r=3.0), GRID, p1, "clear", clear_range=1.5).layers["occ"][ON_AXIS_ROW]
    assert cleared[10] == pytest.approx(0.1) and cleared[13] == pytest.approx(0.1)  # rho < 1.5 - delta
    assert cleared[14] == 0.5 and cleared[29] == 0.5  # nothing beyond the clearing distance, no echo band


def test_range_cap_makes_no_return_values_misses():
    p1 = build_model("p1", "bayes", delta=0.05)
    far = one_reading(r=80.0, max_range=81.0)
    capped = engine(far, GRID, p1, "clear", range_cap=2.0)
    assert capped.counts.capped == 1 and capped.counts.misses == 1
    row = capped.layers["occ"][ON_AXIS_ROW]
    assert row[15] == pytest.approx(0.1) and row[20] == 0.5  # cleared to the cap, never marked
    assert engine(far, GRID, p1, "skip", range_cap=2.0).readings_used == 0
    at_cap = engine(one_reading(r=2.0, max_range=81.0), GRID, p1, "clear", range_cap=2.0)
    assert at_cap.counts.capped == 0 and at_cap.counts.misses == 1  # at its max range, not beyond


def test_a_sensor_of_less_than_a_metre_is_mapped():
    p1 = build_model("p1", "bayes", delta=0.05)
    short = engine(one_reading(r=0.3, max_range=0.5), GRID, p1, "use")
    assert short.readings_used == 1 and short.layers["occ"][ON_AXIS_ROW][3] == pytest.approx(0.9)


def test_a_cleared_miss_reaches_its_clear_range_only():
    # The grid grows to what the readings reach: a miss cleared to 1.5 m reaches 1.5 m, not its
    # echo band beyond.
    p1 = build_model("p1", "bayes", delta=0.15)
    grown = engine(one_reading(r=3.0), None, p1, "clear", clear_range=1.5, resolution=0.1)
    assert grown.extent[2] == pytest.approx(1.5)


def test_invalid_ranges_are_counted_and_skipped():
    readings = Readings(
        t=np.zeros(4),
        x=np.zeros(4),
        y=np.zeros(4),
        theta=np.zeros(4),
        range=np.array([np.nan, 0.0, -1.0, np.inf]),
        fov=np.full(4, 0.4),
        max_range=np.full(4, 3.0),
    )
    result = engine(readings, GRID, build_model("p1"))
    assert result.readings_used == 0 and result.skipped_invalid == 4 and result.cells_touched == 0


def test_defaults_are_the_reports():
    assert report_defaults("p1", "bayes") == {"eps": 0.10, "delta": 0.05}
    assert report_defaults("p2", "bayes") == {"eps": 0.10, "delta": 0.15}
    assert report_defaults("fuzzy", "min") == {"eps": 0.02, "delta": 0.02}
    assert report_defaults("fuzzy", "product") == {"eps": 0.80, "delta": 0.02}
    assert build_model("fuzzy").fusion.name == "product"
    assert build_model("p2", "bayes").options.as_dict() == {"eps": 0.10, "delta": 0.15}
    assert ReadingPolicy().max_range == "skip"


def test_p2_product_is_the_fuzzy_model():
    a = engine(one_reading(), GRID, build_model("p2", "product")).layers
    b = engine(one_reading(), GRID, build_model("fuzzy", "product")).layers
    assert all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"model": "fuzzy", "fuse": "bayes"}, "--model fuzzy cannot use --fuse bayes; it takes product, min"),
        ({"model": "p1", "fuse": "bayes", "eps": 0.0}, "p1/bayes: eps must be in (0, 1); got 0"),
        ({"model": "p2", "fuse": "bayes", "eps": 1.0}, "p2/bayes: eps must be in (0, 1); got 1"),
        ({"model": "fuzzy", "fuse": "min", "eps": 1.5}, "fuzzy/min: eps must be in [0, 1]; got 1.5"),
        ({"model": "p1", "delta": -0.1}, "p1/bayes: delta must be in [0, inf); got -0.1"),
        ({"model": "p1", "eps": float("nan")}, "p1/bayes: eps must be a finite number; got nan"),
        (
            {"model": "p7"},
            "unknown model 'p7'; choose one of p1, p2, p2-literal, fuzzy, ds, rsl, logodds, ray, forward",
        ),
        (
            {"model": "p1", "fuse": "sum"},
            "unknown fusion 'sum'; choose one of bayes, min, product, dempster, yager, costmap, clamped, map",
        ),
        (
            {"model": "p1", "values": {"hit": 0.7}},
            "--model p1/bayes has no parameter 'hit'; its parameters are eps, delta",
        ),
        ({"model": "p1", "eps": 0.2, "values": {"eps": 0.3}}, "--eps and --set eps= disagree"),
    ],
)
def test_parameter_checks_name_the_bound(kwargs, message):
    kwargs = dict(kwargs)  # the parameters are shared by every run of the test
    model = kwargs.pop("model")
    fuse = kwargs.pop("fuse", None)
    with pytest.raises(ParameterError) as caught:
        build_model(model, fuse, **kwargs)
    assert str(caught.value) == message


def test_a_value_given_as_none_keeps_the_default_and_agreeing_values_pass():
    assert build_model("p1", values={"eps": None}).options.eps == 0.1
    assert build_model("p1", eps=0.2, values={"eps": 0.2}).options.eps == 0.2


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"max_range": "drop"}, "unknown --max-range"),
        ({"max_range": "skip", "clear_range": 2.0}, "--clear-range applies to --max-range clear only"),
        ({"max_range": "clear", "clear_range": -1.0}, "--clear-range must be a positive"),
        ({"range_cap": -3.0}, "--range-cap must be a positive"),
        ({"range_cap": 0.0}, "--range-cap must be a positive"),
        ({"max_range": "clear", "clear_range": 0.0}, "--clear-range must be a positive"),
    ],
)
def test_policy_checks(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        ReadingPolicy(**kwargs)


def test_eps_at_or_over_a_half_warns_under_bayes():
    assert build_model("p1", "bayes", eps=0.8).options.warnings() == [
        "eps 0.8 is above 0.5 under bayes: free space gets supports above 0.5 and echoes below, "
        "so the map comes out inverted"
    ]
    assert build_model("p1", "bayes", eps=0.5).options.warnings() == [
        "eps 0.5 makes every support 0.5 under bayes: the map stays blank"
    ]
    assert build_model("p1", "bayes", eps=0.1).options.warnings() == []


@pytest.mark.parametrize(
    "param, shown",
    [
        (Param("mode", "", choices=("a", "b", "c")), "a | b | c"),
        (Param("x", "", hi=1.0, hi_open=False), "(-inf, 1]"),
        (Param("x", "", lo=0.0), "(0, inf)"),
        (Param("x", "", lo=0.0, hi=0.5, lo_open=False), "[0, 0.5)"),
        (Param("x", "", lo=-2.5, hi=1e6, lo_open=False, hi_open=False), "[-2.5, 1e+06]"),
    ],
)
def test_bounds_read_as_intervals_or_choices(param, shown):
    assert param.bounds() == shown


def test_a_parameter_checks_its_value_against_its_bounds_and_says_how_it_failed():
    open_unit = Param("x", "", lo=0.0, hi=1.0)
    closed_unit = Param("x", "", lo=0.0, hi=1.0, lo_open=False, hi_open=False)
    assert closed_unit.check(0) == 0.0 and closed_unit.check("1") == 1.0 and open_unit.check(1e-12) == 1e-12
    for value in (0.0, 1.0, -0.5, 1.5):
        with pytest.raises(ParameterError) as caught:
            open_unit.check(value)
        assert str(caught.value) == f"x must be in (0, 1); got {value:g}"
    with pytest.raises(ParameterError, match=r"^x must be in \[0, 1\]; got 1.5$"):
        closed_unit.check(1.5)
    assert Param("x", "", hi=0.0).check(-1e9) == -1e9  # no lower bound
    with pytest.raises(ParameterError, match="^x must be a number; got True$"):
        open_unit.check(True)  # a switch is not a number: a bool kind takes it
    switch, count = Param("x", "", kind="bool"), Param("x", "", lo=1, hi=9, hi_open=False, kind="int")
    assert [switch.check(v) for v in (True, 0, "off", "Yes", 1.0)] == [True, False, False, True, True]
    assert (count.check(3.0), type(count.check("4"))) == (3, int) and switch.bounds() == "true | false"
    with pytest.raises(ParameterError, match="^x must be a whole number; got 2.5$"):
        count.check(2.5)
    with pytest.raises(ParameterError, match="^x must be true or false; got 'maybe'$"):
        switch.check("maybe")
    assert Param("x", "", optional=True).check(None) is None
    with pytest.raises(ParameterError, match="^x needs a value$"):
        open_unit.check(None)
    with pytest.raises(ParameterError, match="^x must be a number; got '" + "9" * 39 + "a'$"):
        open_unit.check("9" * 39 + "a" * 10)  # long values cut at 40 characters
    with pytest.raises(ParameterError, match="^x must be a finite number; got inf$"):
        open_unit.check("inf")
    word = Param("mode", "", choices=("near", "far"))
    assert word.check("far") == "far"
    with pytest.raises(ParameterError, match="^mode must be one of near, far; got 'close'$"):
        word.check("close")
    with pytest.raises(ParameterError, match="^mode must be one of near, far; got '" + "c" * 40 + "'$"):
        word.check("c" * 50)  # cut at 40 characters here too


# One reading per row: what it is, then (range, x, theta, fov, max_range, scan).
POLICY_TABLE = [
    ("echo", 1.0, 0.0, 0.0, 0.4, 3.0, 0),
    ("at max", 3.0, 0.0, 0.0, 0.4, 3.0, 0),
    ("past max", 3.5, 0.0, 0.0, 0.4, 3.0, 0),
    ("past the cap", 2.5, 0.0, 0.0, 0.4, 3.0, 2),
    ("zero range", 0.0, 0.0, 0.0, 0.4, 3.0, 1),
    ("negative range", -1.0, 0.0, 0.0, 0.4, 3.0, 1),
    ("nan range", math.nan, 0.0, 0.0, 0.4, 3.0, 1),
    ("inf x", 1.0, math.inf, 0.0, 0.4, 3.0, 1),
    ("nan theta", 1.0, 0.0, math.nan, 0.4, 3.0, 1),
    ("zero fov", 1.0, 0.0, 0.0, 0.0, 3.0, 1),
    ("nan fov", 1.0, 0.0, 0.0, math.nan, 3.0, 1),
    ("zero max", 1.0, 0.0, 0.0, 0.4, 0.0, 1),
    ("inf max", 1.0, 0.0, 0.0, 0.4, math.inf, 1),
    ("late echo", 0.5, 0.0, 0.0, 0.6, 3.0, 1),  # scan 1 after scan 2: sorted back into place
]


@pytest.mark.parametrize(
    "policy, kept, ranges, misses",
    [
        (ReadingPolicy("use"), ["echo", "at max", "past max", "late echo", "past the cap"], [1, 3, 3, 0.5, 2.5], 0),
        (ReadingPolicy("skip"), ["echo", "late echo", "past the cap"], [1, 0.5, 2.5], 0),
        (
            ReadingPolicy("skip-occupied"),
            ["echo", "at max", "past max", "late echo", "past the cap"],
            [1, 3, 3, 0.5, 2.5],
            2,
        ),
        (
            ReadingPolicy("clear", 1.5),
            ["echo", "at max", "past max", "late echo", "past the cap"],
            [1, 1.5, 1.5, 0.5, 2.5],
            2,
        ),
        (
            ReadingPolicy("clear", 1.5, range_cap=2.0),
            ["echo", "at max", "past max", "late echo", "past the cap"],
            [1, 1.5, 1.5, 0.5, 1.5],
            3,
        ),
        (ReadingPolicy("skip", range_cap=2.0), ["echo", "late echo"], [1, 0.5], 0),
    ],
)
def test_prepare_sorts_each_reading_into_echo_miss_or_skipped(policy, kept, ranges, misses):
    from gridmap.engine import prepare

    names = [row[0] for row in POLICY_TABLE]
    columns = list(zip(*(row[1:] for row in POLICY_TABLE), strict=True))
    table = Readings(
        t=np.arange(len(names), dtype=float),
        x=np.array(columns[1]),
        y=np.zeros(len(names)),
        theta=np.array(columns[2]),
        range=np.array(columns[0]),
        fov=np.array(columns[3]),
        max_range=np.array(columns[4]),
        scan=np.array(columns[5]),
    )
    prepared, counts = prepare(table, policy)
    assert [names[int(t)] for t in prepared.t] == kept  # in scan order, stable within a scan
    np.testing.assert_array_equal(prepared.r, ranges)
    cap = policy.range_cap or math.inf
    np.testing.assert_array_equal(prepared.max_range, np.minimum(3.0, cap))
    np.testing.assert_array_equal(prepared.half, [0.6 / 2 if n == "late echo" else 0.4 / 2 for n in kept])
    assert prepared.miss.sum() == misses and not prepared.miss[[names[int(t)] == "echo" for t in prepared.t]].any()
    np.testing.assert_array_equal(prepared.scan, np.sort(prepared.scan))
    assert vars(counts) == {
        "used": len(kept),
        "misses": misses,
        "skipped_invalid": 9,
        "skipped_max_range": 5 - len(kept),
        "capped": 1 + 1 + 1 if policy.range_cap else 0,  # past max, at max and past the cap all lie beyond 2 m
    }
    assert counts.skipped == 9 + 5 - len(kept)


def test_a_policy_describes_itself_and_refuses_what_it_cannot_do():
    assert ReadingPolicy().describe() == "max-range skip"
    assert ReadingPolicy("clear", 1.5, range_cap=8.0).describe() == "max-range clear to 1.5 m, range cap 8 m"
    for kwargs, message in [
        ({"max_range": "drop"}, "unknown --max-range 'drop'; choose one of skip, use, skip-occupied, clear"),
        (
            {"max_range": "skip", "clear_range": 2.0},
            "--clear-range applies to --max-range clear only (now --max-range skip)",
        ),
        ({"max_range": "clear", "clear_range": -1.0}, "--clear-range must be a positive number of metres, got -1.0"),
        ({"range_cap": math.inf}, "--range-cap must be a positive number of metres, got inf"),
    ]:
        with pytest.raises(ParameterError) as caught:
            ReadingPolicy(**kwargs)
        assert str(caught.value) == message
    a = Counts(1, 2, 3, 4, 5)
    a += Counts(10, 20, 30, 40, 50)
    assert vars(a) == {"used": 11, "misses": 22, "skipped_invalid": 33, "skipped_max_range": 44, "capped": 55}


def test_certain_supports_fuse_to_infinite_logs_without_a_warning():
    # A support of exactly 0 or 1 is allowed; numpy would print its warning on a user's stderr.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert base.log(np.array([0.0]))[0] == -np.inf
        assert list(base.logit(np.array([0.0, 1.0]))) == [-np.inf, np.inf]
        assert base.sigmoid(np.array([-1e4]))[0] == 0.0
        assert ds._log(np.float64(0.0)) == -np.inf
        fused = ds._yager({"occ": 1.0, "ept": 0.0, "unk": 0.0, "log_keep": 0.0}, {"occ": 0.0, "ept": 1.0, "unk": 0.0})
        assert fused["log_keep"] == -np.inf
