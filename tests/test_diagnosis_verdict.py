"""The verdict's words where the evidence is split (tdem.app.diagnosis._verdict), on rows as
diagnose makes them: a candidate that fits far better than wrong parameters but that neither its
residual nor a signature bears out is not called a parameter misfit, and a further effect held
back so is named beside what is left. (First seen on YADE tracks made with other values than the
test corpus's, `benchmarks/blind_corpus.py`: a restitution exponent of 0.12 alone, and 0.2 beside a
side force of 0.2 m/s^2, both now selected, tests/test_yade_corpus.py; the rows here are theirs
as they were, with their evidence missing.)"""

from tdem.app.diagnosis import _verdict


def row(effect, fitted, rmse_after, cut, beyond, explains=False, significant=True, agree=True, holds=True,
        lacks=("the residual in impact", "a signature")):
    return {"effect": effect, "fitted": fitted, "rmse_after": rmse_after, "rmse_cut": cut, "score": -1000.0,
            "cut_beyond_floor": beyond, "explains": explains, "significant": significant,
            "tracks_agree": agree, "without_best_track": {"holds": holds}, "lacks": [] if explains else list(lacks)}


RIVAL = {"rmse_after": 0.0758, "rmse_cut": 0.91, "explains": True}


def test_a_candidate_far_beyond_the_rival_is_not_called_a_misfit():
    ranking = [row("velocity_restitution", {"exponent": 0.1184}, 0.049, 0.94, 0.35)]
    text = _verdict([], ranking, RIVAL, 0.865, 0.865, 0.0159)
    assert "no candidate effect explains" in text
    assert "wrong parameters explain it" not in text
    assert "velocity_restitution (exponent = 0.1184) reaches 0.049 m, 35% beyond that" in text
    assert "cannot tell the two apart" in text


def test_a_candidate_no_better_than_the_rival_leaves_the_verdict_to_it():
    # the YADE control: a tiny exponent fits nearly as well as the restitution YADE's step gives
    for r in (row("velocity_restitution", {"exponent": 0.0066}, 0.025, 0.64, -0.13),
              row("velocity_restitution", {"exponent": 0.1}, 0.049, 0.94, 0.35, agree=False),
              row("velocity_restitution", {"exponent": 0.1}, 0.049, 0.94, 0.35, holds=False),
              row("velocity_restitution", {"exponent": 0.1}, 0.049, 0.94, 0.35, significant=False)):
        text = _verdict([], [r], {"rmse_after": 0.0221, "rmse_cut": 0.68, "explains": True}, 0.0696, 0.0696, 0.016)
        assert text.endswith(": wrong parameters explain it"), text


def test_a_further_effect_held_back_is_named_beside_what_is_left():
    selected = [{"effect": "body_force", "fitted": {"acceleration": (0.0, 0.204, 0.0)}}]
    first = [row("body_force", {"acceleration": (0.0, 0.204, 0.0)}, 0.945, 0.57, 0.52, explains=True)]
    beside = [row("velocity_restitution", {"exponent": 0.2}, 0.0753, 0.92, 0.92, lacks=["a signature"]),
              row("air_drag", {"cd": 0.07}, 0.94, 0.0, 0.0, significant=False)]
    rounds = [{"with": [], "ranking": first}, {"with": ["body_force"], "ranking": beside}]
    text = _verdict(selected, first, {"rmse_after": 1.97, "rmse_cut": 0.1, "explains": False}, 2.18, 0.945,
                    0.0146, rounds)
    assert text.startswith("body_force (acceleration = [0, 0.204, 0]) explains part of the residual")
    assert ("0.945 m is left (64.7 x the noise floor): velocity_restitution (exponent = 0.2) would cut it by 92%, "
            "but it lacks a signature (not taken)") in text
    # nothing beside it that the statistics bear out, or the selection ended at its limit (no round
    # beside the last effect): what is left is still far above the noise, and no candidate is named
    rounds[1]["ranking"] = beside[1:]
    for r in (rounds, rounds[:1]):
        text = _verdict(selected, first, None, 2.18, 0.945, 0.0146, r)
        assert text.endswith("0.945 m is left (64.7 x the noise floor) and no other candidate takes it: what makes "
                             "it is not among them (an effect they lack, or the model's own geometry), and the "
                             "fitted value may stand in for it"), text
        assert "velocity_restitution" not in text


def test_an_effect_that_leaves_little_explains_the_residual():
    """What the found effect leaves within LEFT_OVER noise floors (the corpus's air drag: 0.063 m
    at a floor of 0.0158 m, the two codes' own difference) is not called unexplained."""
    selected = [{"effect": "air_drag", "fitted": {"cd": 9.92}}]
    first = [row("air_drag", {"cd": 9.92}, 0.063, 0.97, 0.96, explains=True)]
    rounds = [{"with": [], "ranking": first}, {"with": ["air_drag"], "ranking": []}]
    text = _verdict(selected, first, {"rmse_after": 1.58, "rmse_cut": 0.16, "explains": False}, 1.88, 0.063,
                    0.0158, rounds)
    assert text == "air_drag (cd = 9.92) explains the residual: RMSE 1.88 -> 0.063 m (97% less); wrong " \
                   "parameters alone reach 1.58 m"
    # the same effect leaving 43 noise floors (YADE's local damping 0.05 taken for a drag of cd 7.1)
    text = _verdict([{"effect": "air_drag", "fitted": {"cd": 7.09}}], first, None, 1.51, 0.686, 0.0159, rounds)
    assert text.startswith("air_drag (cd = 7.09) explains part of the residual: RMSE 1.51 -> 0.686 m")
    assert "0.686 m is left (43.1 x the noise floor) and no other candidate takes it" in text


def test_a_parameter_misfit_names_the_values_it_moved():
    """Each value the rival moved, in the order it took them, with its uncertainty and the
    scenario's value (YADE's local damping 0.05, benchmarks/blind_corpus.py)."""
    rival = {"rmse_after": 0.0519, "rmse_cut": 0.97, "explains": True,
             "fitted": {"groups.block.local_damping": 0.05077, "contacts.block-slope.kn": 1.044e8},
             "nominal": {"groups.block.local_damping": 0.0, "contacts.block-slope.kn": 1.0e8},
             "uncertainty": {"groups.block.local_damping": 0.0023, "contacts.block-slope.kn": 5.8e6}}
    ranking = [row("air_drag", {"cd": 7.09}, 0.686, 0.55, -12.0, explains=False)]
    text = _verdict([], ranking, rival, 1.51, 1.51, 0.0152)
    assert text.endswith(": wrong parameters explain it (groups.block.local_damping 0.05077 ± 0.0023, was 0; "
                         "contacts.block-slope.kn 1.044e+08 ± 5.8e+06, was 1e+08)"), text

    # what they leave far above the noise: only part of it (a rival reaching 0.5 m at a 1.5 cm floor)
    text = _verdict([], ranking, {**rival, "rmse_after": 0.5}, 1.51, 1.51, 0.0152)
    assert ": wrong parameters explain part of it (groups.block.local_damping 0.05077" in text, text
    assert text.endswith("; 0.5 m is left (32.9 x the noise floor), which neither they nor a candidate take: what "
                         "makes it is not among them"), text


def test_a_residual_nothing_takes_is_said_to_lie_outside_the_model():
    """YADE's toe floor rebounding at 0.2 where the rest does at 0.4 (a soft floor): no candidate
    and no base value takes it (best cut 8 %, the rival 9 %), and the verdict says where to look."""
    ranking = [row("velocity_restitution", {"exponent": 0.02}, 0.70, 0.08, 0.0, explains=False)]
    rival = {"rmse_after": 0.694, "rmse_cut": 0.09, "explains": False, "fitted": {}, "nominal": {}}
    text = _verdict([], ranking, rival, 0.764, 0.764, 0.0155)
    assert text.endswith("(9% less): neither a candidate nor the base model's own parameters take it, so what makes "
                         "it is not among them (`tdem compare` shows where along the tracks the error grows)"), text
    # the data within the noise: nothing to say beyond the figures
    text = _verdict([], ranking, rival, 0.05, 0.05, 0.0155)
    assert "neither a candidate" not in text


def test_a_block_off_its_path_is_more_than_noise_whatever_the_noise():
    """On 25 Hz tracks with 5 cm more noise the wind's body force left 0.46 m at a floor of
    0.08 m: 5.7 floors, within LEFT_OVER, but a systematic 0.45 m against a 0.25 m sphere."""
    selected = [{"effect": "body_force", "fitted": {"acceleration": (-0.121, 0.103, 0.0)}}]
    first = [row("body_force", {"acceleration": (-0.121, 0.103, 0.0)}, 0.46, 0.67, 0.55, explains=True)]
    rounds = [{"with": [], "ranking": first}, {"with": ["body_force"], "ranking": []}]
    assert "explains the residual" in _verdict(selected, first, None, 1.41, 0.46, 0.0802, rounds)
    text = _verdict(selected, first, None, 1.41, 0.46, 0.0802, rounds, scale=0.25)
    assert "explains part of the residual" in text and "no other candidate takes it" in text, text
    # the corpus's air drag: 0.063 m left at 0.0158 m, a systematic 0.061 m against 0.25 m
    air = [{"effect": "air_drag", "fitted": {"cd": 9.92}}]
    assert "explains the residual" in _verdict(air, first, None, 1.88, 0.063, 0.0158, rounds, scale=0.25)


def test_a_candidate_that_takes_much_but_lacks_evidence_is_named_not_dismissed():
    """10 Hz tracks with 10 cm more noise of a side force and an exponent: the body force cut 56 %
    but was not taken; the verdict names it rather than calling the residual outside the model."""
    ranking = [row("body_force", {"acceleration": (0.0, 0.2, 0.0)}, 0.97, 0.56, 0.51, explains=False,
                   agree=False, lacks=["tracks that agree"])]
    rival = {"rmse_after": 1.98, "rmse_cut": 0.1, "explains": False, "fitted": {}, "nominal": {}}
    text = _verdict([], ranking, rival, 2.2, 2.2, 0.153, scale=0.25)
    assert text.endswith(": body_force (acceleration = [0, 0.2, 0]) would take 56% of it, but the evidence does "
                         "not bear it out (it lacks tracks that agree); see its row"), text
    assert "not among them" not in text
