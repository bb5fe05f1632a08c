"""Synthetic bites and swallows: reproducibility, timing rules with their sources, file output."""

import json

import numpy as np
import pytest

from buccalmass.errors import InputError
from buccalmass.recordings.readers import read_recording
from buccalmass.recordings.synth import (
    EMG_CHANNEL,
    ENG_CHANNEL,
    SynthParams,
    default_behaviour_set,
    synth_file,
    synthesize_behaviour,
    write_recording,
)


def test_same_seed_same_recording_different_seed_different():
    a, b, c = (synthesize_behaviour("swallow", s) for s in (4, 4, 5))
    for name in (EMG_CHANNEL, ENG_CHANNEL):
        np.testing.assert_array_equal(a.recording[name], b.recording[name])
        assert not np.array_equal(a.recording[name][:1000], c.recording[name][:1000])
    assert a.truth.cycle_s == b.truth.cycle_s != c.truth.cycle_s


def test_default_set_is_nine_bites_six_swallows_and_reproducible():
    first, again, other = default_behaviour_set(0), default_behaviour_set(0), default_behaviour_set(1)
    assert [s.truth.behaviour for s in first] == ["bite"] * 9 + ["swallow"] * 6  # paper Results
    assert [s.truth.seed for s in first] == [s.truth.seed for s in again]
    assert [s.truth.seed for s in first] != [s.truth.seed for s in other]
    assert len({round(s.truth.cycle_s, 6) for s in first}) == 15  # animal-to-animal variation


def test_timing_rules_from_the_paper():
    p = SynthParams()
    for s in default_behaviour_set(7):
        t = s.truth
        frac = (t.i2_off_s - t.i2_on_s) / t.cycle_s
        assert 0.5 <= frac <= 2 / 3  # paper Discussion: I2 stimulated half to two thirds of the time
        if t.behaviour == "bite":  # Introduction / Fig. 6 caption: I1/I3 input during protraction
            assert 5.0 <= t.cycle_s <= 7.0  # paper Discussion: a bite completes in under 7 s
            assert t.i2_off_s - t.i2_on_s <= 7.0 * 2 / 3  # hence at most ~5 s (paper: "5-6 s" maximum)
            assert t.i2_on_s < t.large_onset_s < t.peak_protraction_s
        else:  # ... and only after full protraction in swallows
            assert t.large_onset_s >= t.peak_protraction_s
            # protraction of 0.28 ± 0.07 BML (Neustadter et al. 2002) at a mean speed of half of
            # 4.0 mm/s (paper Fig 4c caption; triangular profile), BML 17.06 mm: 1.79-2.99 s
            assert 0.21 * 17.06 / 2.0 - 1e-6 <= t.i2_off_s - t.i2_on_s <= 0.35 * 17.06 / 2.0 + 1e-6
        hz = t.emg_burst_amplitude_v * 1e3 * 7.0  # Table 1 scaling 7.0 Hz/mV
        assert 15.0 - 1e-9 <= hz <= 25.0 + 1e-9  # Hurwitz et al. 1996: B31/B32 fire at 15-25 Hz
        assert s.recording.sampling_rate_hz == p.sampling_rate_hz
        assert set(t.spike_classes) == {"small", "medium", "large"}


def test_emg_is_a_burst_during_protraction():
    s = synthesize_behaviour("bite", 3)
    t, x = s.recording.time_s, s.recording[EMG_CHANNEL]
    during = (t > s.truth.i2_on_s + 0.3) & (t < s.truth.i2_off_s - 0.3)
    before = t < s.truth.i2_on_s
    assert np.mean(np.abs(x[during])) == pytest.approx(s.truth.emg_burst_amplitude_v, rel=0.1)
    assert np.std(x[before]) < 0.1 * np.std(x[during])


def test_unknown_behaviour():
    with pytest.raises(InputError, match="behaviour must be one of bite, swallow"):
        synthesize_behaviour("chew", 1)


def test_synth_file_writes_recording_and_truth(tmp_path):
    out, truth = tmp_path / "s.mat", tmp_path / "s.json"
    synth = synth_file("swallow", 2, out, truth_path=truth)
    back = read_recording(out, emg=EMG_CHANNEL, eng=ENG_CHANNEL)
    np.testing.assert_array_equal(back[ENG_CHANNEL], synth.recording[ENG_CHANNEL])
    data = json.loads(truth.read_text())
    assert data["behaviour"] == "swallow" and len(data["spike_times_s"]) == synth.truth.spike_times_s.size


def test_write_recording_rejects_unknown_suffix_and_leaves_nothing(tmp_path):
    s = synthesize_behaviour("bite", 1)
    with pytest.raises(InputError, match=r"x\.wav: cannot write recordings as \.wav"):
        write_recording(s.recording, tmp_path / "x.wav")
    assert list(tmp_path.iterdir()) == []


def _recordings(behaviours):
    return [(b.recording[EMG_CHANNEL], b.recording[ENG_CHANNEL], b.truth.spike_times_s) for b in behaviours]


def test_noise_memo_gives_the_numbers_of_a_fresh_draw():
    from buccalmass.recordings import synth

    # another I2 drive draws the same noises (same seeds, same order of draws): the memo's case
    strong = SynthParams(bite_i2_hz=(22.5, 37.5))
    synth._noise_memo.clear()
    fresh = _recordings(default_behaviour_set(3, strong, only="bite"))
    default_behaviour_set(3, only="bite")  # fills the memo with these seeds' noises
    assert len(synth._noise_memo) > 0
    for a, b in zip(fresh, _recordings(default_behaviour_set(3, strong, only="bite"))):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)  # bit for bit
    synth._noise_memo.clear()


def test_noise_memo_keys_on_generator_state_and_arguments():
    from buccalmass.recordings import synth

    synth._noise_memo.clear()
    draw = lambda seed, n=1000, band=(20.0, 1000.0), sd=1.0: synth._bandpass_noise(  # noqa: E731
        np.random.default_rng(seed), n, 10_000.0, band, sd)
    first = draw(1)
    assert not np.array_equal(first, draw(2))  # another state
    assert not np.array_equal(first, draw(1, band=(300.0, 3000.0)))
    assert not np.array_equal(first, draw(1, sd=2.0))
    assert draw(1, n=999).size == 999
    # a hit leaves the generator where the draw would have: the next numbers are the same
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    synth._bandpass_noise(rng_a, 500, 10_000.0, (20.0, 1000.0), 1.0)  # miss
    hit = synth._bandpass_noise(rng_b, 500, 10_000.0, (20.0, 1000.0), 1.0)  # hit
    assert rng_a.standard_normal() == rng_b.standard_normal()
    hit[:] = 0.0  # the caller's own array: the memo keeps its copy
    assert np.any(synth._bandpass_noise(np.random.default_rng(5), 500, 10_000.0, (20.0, 1000.0), 1.0) != 0.0)
    for seed in range(100, 101 + synth.NOISE_MEMO_SIZE):  # one more than it keeps: the oldest is dropped
        draw(seed, n=100)
    assert len(synth._noise_memo) == synth.NOISE_MEMO_SIZE
    assert synth._generator_key(np.random.default_rng(100)) not in {k[0] for k in synth._noise_memo}
    synth._noise_memo.clear()


def test_spikes_added_at_once_equal_spike_by_spike():
    from buccalmass.recordings.synth import _add_spikes, _spike_waveform

    fs, n = 10_000.0, 400
    times = np.array([0.0002, 0.0101, 0.01033, 0.0104, 0.0398])  # overlapping, and cut at both ends
    amps = np.array([1.0, 0.5, -0.25, 2.0, 1.5])
    base = np.random.default_rng(0).standard_normal(n)
    expected = base.copy()
    for ts, a in zip(times, amps):  # one spike at a time, in order
        k = int(np.round(ts * fs)) + np.arange(-10, 16)
        k = k[(k >= 0) & (k < n)]
        expected[k] += a * _spike_waveform(k / fs - ts)
    got = base.copy()
    _add_spikes(got, times, amps, fs)
    np.testing.assert_array_equal(got, expected)  # bit for bit: the same sums in the same order
    _add_spikes(got, np.empty(0), np.empty(0), fs)  # no spike: unchanged
    np.testing.assert_array_equal(got, expected)
