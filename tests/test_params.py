"""One parameter table (core.params): the CLI, DesignParams, the batch and segment options
and stage staleness all come from it, with the same defaults (issue 20)."""
import dataclasses

from MetamoldWorkbench.core import cli, params, pipeline


def _subparser(name):
    return cli.build_parser()._subparsers._group_actions[0].choices[name]


def _options(parser):
    return {o: a for a in parser._actions for o in a.option_strings}


def test_every_parameter_is_a_design_option_with_its_default_and_help():
    opts = _options(_subparser("design"))
    for p in params.PARAMS:
        a = opts[p.flag]
        want = list(p.default) if isinstance(p.default, tuple) else p.default
        assert a.default == want, p.name
        assert a.help.lower().startswith(p.help[:20].lower()), p.name
    # and nothing else of the design is an option of its own
    own = {"-h", "--help", "-o", "--out", "--materials", "--document-spec",
           "--document-only", "--work", "--no-cache", "--progress"}
    assert set(opts) - own == {p.flag for p in params.PARAMS}


def test_design_params_defaults_are_the_tables():
    fields = {f.name: f for f in dataclasses.fields(pipeline.DesignParams)}
    d = pipeline.DesignParams()
    for p in params.PARAMS:
        assert p.name in fields, p.name
        want = list(p.default) if isinstance(p.default, tuple) else p.default
        if p.name != "shrinkage":          # a fraction in the engine, a percentage outside
            assert getattr(d, p.name) == want, p.name


def test_parsed_options_become_design_params():
    a = cli.build_parser().parse_args(
        ["design", "x.stl", "-o", "o", "--clearance", "12", "--fixed-direction=0,0,-2",
         "--forbid-cone=1,0,0:30", "--smoothing", "0.2", "--vent-diameter", "4",
         "--shrinkage", "1.5"])
    p = cli._params(a)
    assert p.clearance_mm == 12.0 and p.lam == 0.2 and p.vent_diameter_mm == 4.0
    assert p.fixed_directions == [[0.0, 0.0, -1.0]]
    assert p.forbidden_cones == [[[1.0, 0.0, 0.0], 30.0]]
    assert abs(p.shrinkage - 0.015) < 1e-12
    assert p.directions == 650 and p.faces == 60000


def test_batch_and_segment_options_follow_the_table():
    batch, segment = _options(_subparser("batch")), _options(_subparser("segment"))
    for p in params.PARAMS:
        assert (p.flag in batch) == p.batch, p.name
        assert (p.flag in segment) == p.segment, p.name
    fields = _options(_subparser("fields"))
    assert {p.flag for p in params.PARAMS if p.flag in fields} == \
        {params.BY_NAME[n].flag for n in params.FIELDS} == \
        {"--size", "--faces", "--largest", "--directions", "--device"}


def test_cli_arguments_round_trip():
    values = {"size": 80.0, "directions": 162, "max_pieces": 2, "clearance_mm": 12.5,
              "fixed_directions": [(0.0, -0.6, 0.8)], "forbidden_cones": ["1,0,0:30"],
              "largest": True, "shrinkage": 0.0, "silicone": "platinum-1to1", "resin": "",
              "bed": [200, 200, 180], "max_occluded_area": None}
    args = params.cli_arguments(values)
    assert "--resin=" not in " ".join(args) and "--max-occluded-area" not in " ".join(args)
    p = cli._params(cli.build_parser().parse_args(["design", "x.stl", "-o", "o"] + args))
    assert (p.size, p.directions, p.max_pieces, p.clearance_mm, p.largest) == \
        (80.0, 162, 2, 12.5, True)
    assert p.fixed_directions == [[0.0, -0.6, 0.8]]
    assert p.forbidden_cones == [[[1.0, 0.0, 0.0], 30.0]]
    assert p.bed == [200.0, 200.0, 180.0] and p.shrinkage == 0.0


def test_a_change_makes_stale_only_the_stages_that_read_it():
    """Directions feeds visibility, and through it moldability and the rest, but not
    topology or tubeness (the old list-order rule marked both)."""
    assert params.stale_stages(["Directions"]) == [
        "visibility", "moldability", "segmentation", "parting", "metamold", "export"]
    assert params.stale_stages(["Clearance"]) == ["parting", "metamold", "export"]
    assert params.stale_stages(["Silicone"]) == ["export"]
    assert params.stale_stages(["SourceMesh"]) == list(params.STAGE_PARENTS)
    assert params.stale_stages(["Faces", "Silicone"]) == list(params.STAGE_PARENTS)
    assert params.stale_stages(["Label"]) == []
