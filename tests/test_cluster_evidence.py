"""The label-free evidence of types (distinct.cluster_evidence) and the run's verdict."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from distinct.cluster_evidence import (
    agreement,
    consensus,
    null_silhouette_test,
    types_verdict,
)
from distinct.cluster_quality import descriptor_support
from distinct.clustering import agglomerative, kmeans
from distinct.recluster import ReclusterCallback


def test_two_separate_blobs_beat_the_gaussian_null_and_one_blob_does_not():
    rng = np.random.default_rng(0)
    blobs = np.r_[rng.normal(-3, 1, (60, 4)), rng.normal(3, 1, (60, 4))]
    one = rng.normal(0, 1, (120, 4)) * [3.0, 1.0, 1.0, 1.0]  # elongated, no types
    two = null_silhouette_test(blobs, 2, agglomerative, num_references=9)
    single = null_silhouette_test(one, 2, agglomerative, num_references=9)
    assert two["p_value"] == pytest.approx(0.1) and two["statistic"] > two["null_q95"]
    assert single["p_value"] > 0.1 and single["statistic"] < single["null_q95"] + 0.05
    assert 0.0 < single["null_mean"] <= single["null_q95"]


def test_null_test_keeps_unit_rows_on_the_sphere_and_subsamples_large_embeddings():
    rng = np.random.default_rng(1)
    z = rng.normal(size=(300, 5))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    seen = []

    def spy(x, c, seed=0):
        seen.append(x)
        return kmeans(x, c, seed=seed)

    null_silhouette_test(z, 2, spy, num_references=2, max_shapes=100)
    assert all(len(x) == 100 for x in seen)
    assert np.allclose(np.linalg.norm(seen[-1], axis=1), 1.0, atol=1e-5)


def test_consensus_and_agreement_are_nmi_up_to_relabelling():
    a = np.repeat([0, 1], 5)
    assert consensus(a, [1 - a, a]) == pytest.approx(1.0)
    assert agreement(a, 1 - a) == pytest.approx(1.0)
    b = np.repeat([0, 1], 4)  # independent of its own alternation
    assert agreement(b, np.tile([0, 1], 4)) == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(consensus(a, []))


def test_verdict_names_the_first_failing_test_and_nan_fails():
    thresholds = {"s": 0.25, "v": 0.8}
    assert types_verdict({"s": 0.5, "v": 0.9}, thresholds).test == "all"
    verdict = types_verdict({"s": 0.1, "v": 0.5}, thresholds)
    assert (verdict.has_types, verdict.test) == (False, "s")
    assert types_verdict({"s": 0.5, "v": float("nan")}, thresholds).test == "v"
    assert types_verdict({"s": 0.5, "v": 0.9}, thresholds, empty_clusters=1).test == \
        "empty_clusters"
    assert verdict.summary() == "s 0.100 (>= 0.25), v 0.500 (>= 0.80)"


def two_types(thresholds: dict[str, float]) -> ReclusterCallback:
    """A callback whose bank holds two tight clusters of 6 shapes, assigned as they are."""
    rc = ReclusterCallback(2, functools.partial(kmeans, n_init=2),
                           clustered_thresholds=thresholds)
    rng = np.random.default_rng(0)
    rc.bank = np.r_[np.tile([1.0, 0.0], (6, 1)), np.tile([0.0, 1.0], (6, 1))]
    rc.bank += rng.normal(0, 0.01, rc.bank.shape)
    rc.assignments = np.repeat([0, 1], 6)
    return rc


def test_separation_reports_every_figure_and_decides_by_the_configured_thresholds():
    rc = two_types({"cluster_silhouette": 0.25, "cluster_view_agreement": 0.9})
    rc.previous_assignments = 1 - rc.assignments
    rc.assignment_history = [rc.assignments, np.tile([0, 1], 6)]
    rc.view_assignments = rc.assignments.copy()
    rc.view_assignments[0] = 1  # one shape changes side with its sample
    sep = rc.separation()
    assert sep["cluster_stability"] == pytest.approx(1.0)
    assert sep["cluster_consensus"] == pytest.approx(0.5)
    expected = agreement(rc.assignments, rc.view_assignments)
    assert sep["cluster_view_agreement"] == pytest.approx(expected) and expected < 0.9
    assert (sep["clustered"], sep["types_test"]) == (False, "cluster_view_agreement")
    rc.view_assignments = rc.assignments.copy()
    assert rc.separation()["clustered"] and rc.separation()["types_test"] == "all"


def test_unknown_threshold_figure_is_a_clear_error():
    with pytest.raises(ValueError, match="clustered_thresholds.*'silhuette'"):
        ReclusterCallback(2, kmeans, clustered_thresholds={"silhuette": 0.3})


def test_descriptor_support_is_the_silhouette_in_the_descriptor_over_its_own_clusters():
    # 1-D descriptor: two points at 0 and 1 and two at 10 and 11; hand-computed silhouettes
    embedding = np.array([[0.0], [1.0], [10.0], [11.0]])
    types = np.array([0, 0, 1, 1])  # a = 1 everywhere, b = 10.5 at 0 and 11, 9.5 at 1 and 10
    s_types = np.mean([1 - 1 / 10.5, 1 - 1 / 9.5, 1 - 1 / 9.5, 1 - 1 / 10.5])
    support = descriptor_support(types, (embedding, s_types))
    assert support == pytest.approx(1.0)
    across = np.array([0, 1, 0, 1])  # {0, 10} and {1, 11}: a = 10, b = 6, 5, 5, 6
    s_across = np.mean([(6 - 10) / 10, (5 - 10) / 10, (5 - 10) / 10, (6 - 10) / 10])
    assert descriptor_support(across, (embedding, s_types)) == pytest.approx(s_across / s_types)
    assert np.isnan(descriptor_support(types, (embedding, 0.0)))


def test_descriptor_support_decides_only_where_a_descriptor_was_measured():
    rc = two_types({"cluster_silhouette": 0.25, "cluster_descriptor_support": 0.5})
    rc.previous_assignments = rc.assignments
    sep = rc.separation()  # random or network first bank: no descriptor, its test dropped
    assert np.isnan(sep["cluster_descriptor_support"])
    assert (sep["clustered"], sep["types_test"]) == (True, "all")
    # the descriptor sees a continuum the network's split does not follow
    rc.descriptor_embedding = np.tile(np.arange(12.0)[:, None] % 2, (1, 3))
    rc.first_clustering = {"first_clustering_silhouette": 1.0}
    sep = rc.separation()
    assert sep["cluster_descriptor_support"] < 0.5
    assert (sep["clustered"], sep["types_test"]) == (False, "cluster_descriptor_support")
    rc.descriptor_embedding = rc.bank.copy()  # the descriptor sees the network's types
    assert rc.separation()["clustered"]


def test_the_warning_says_which_test_failed_and_what_a_failed_descriptor_support_means(caplog):
    import logging

    from distinct.train import report_separation

    metrics = {"cluster_sizes": [41, 59], "cluster_silhouette": 0.85,
               "cluster_descriptor_support": -0.07, "clustered": False,
               "types_test": "cluster_descriptor_support",
               "types_figures": "cluster_descriptor_support -0.070 (>= 0.50)"}
    with caplog.at_level(logging.INFO, logger="distinct.train"):
        report_separation(metrics)
    assert "descriptor_support -0.070" in caplog.records[0].getMessage()
    warning = caplog.records[-1].getMessage()
    assert "cluster_descriptor_support fails" in warning and "continuum" in warning
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="distinct.train"):
        report_separation({**metrics, "types_test": "cluster_stability"})
    assert "continuum" not in caplog.records[-1].getMessage()
    assert "train longer" in caplog.records[-1].getMessage()
