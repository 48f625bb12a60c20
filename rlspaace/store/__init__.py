"""HDF5 result files, the ``results/last_scenario`` pointer and the results-folder lock.

Layout: docs/results_layout.md. Modules: ``records`` (in-memory records), ``atomic``
(the one write layer: atomic replacement, the refusals naming path and reason, UTF-8 text,
stale temporary files, umask), ``h5`` (checksummed datasets,
provenance, the safe reader :func:`open_result`), ``results`` (runs and metrics),
``training`` (agent tables: the one format and its exact reconstruction), ``paths``
(result paths, last_scenario, :func:`results_lock`).

Every reader raises :class:`ResultFileError` (a UserError: exit 2) naming the file and
the problem; :class:`ResultsLocked` refuses a second writer of one scenario folder.
"""

from rlspaace.store.atomic import (STALE_TMP_AGE_S, atomic_path, make_folder, remove_stale_tmp, write_bytes,
                                   write_refusal, write_text)
from rlspaace.store.checkpoint import CHECKPOINT_FILE, Checkpoint, checkpoint_file, read_checkpoint
from rlspaace.store.errors import ResultFileError, ResultsLocked
from rlspaace.store.sweep import read_sweep, write_sweep
from rlspaace.store.h5 import (DIGEST_ATTR, FILTERS, FORMAT_VERSION, KINDS, atomic_h5, attributes_digest,
                               open_result, read_provenance, refuse_foreign, verify, write_attrs, write_dataset,
                               write_provenance)
from rlspaace.store.paths import (DEEP_AGENTS, deep_normaliser_file, deep_policy_file, deep_provenance_file,
                                  read_deep_runs)
from rlspaace.store.paths import (LAST_SCENARIO_FILE, LOCK_FILE, LastScenario, evaluation_file, figures_dir,
                                  lock_holder, read_last_scenario, results_lock, results_path, scenario_dir,
                                  simulation_file, training_file, tuning_file, write_last_scenario)
from rlspaace.store.records import AgentMeta, AgentRecord, RunRecord, Signal, SparseTransitions
from rlspaace.store.results import (DEFAULT_METRIC_UNITS, append_results, list_runs, read_metrics,
                                    read_metrics_from, read_run, read_runs, save_results, write_metrics,
                                    write_run)
from rlspaace.store.training import (DecisionMatrix, agent_records, list_agents,
                                     read_agent, read_agent_metas, read_decision_matrices, read_hyperparameters, read_tables,
                                     read_training_curve, write_agent, write_training)
from rlspaace.store.paths import seed_dir, seed_evaluation_file, seed_training_file
from rlspaace.store.tuning import NotTuned, read_tuning, write_tuning
from rlspaace.store.seeds import copy_result

__all__ = [
    "read_sweep", "write_sweep", "CHECKPOINT_FILE", "Checkpoint", "checkpoint_file", "read_checkpoint",
    "STALE_TMP_AGE_S", "atomic_path", "remove_stale_tmp", "make_folder", "write_bytes", "write_refusal", "write_text", "ResultFileError", "ResultsLocked", "DIGEST_ATTR",
    "FILTERS", "FORMAT_VERSION", "KINDS", "atomic_h5", "attributes_digest", "open_result", "refuse_foreign", "read_provenance",
    "verify", "write_attrs", "write_dataset", "write_provenance", "LAST_SCENARIO_FILE", "LOCK_FILE",
    "LastScenario", "evaluation_file", "figures_dir", "lock_holder", "read_last_scenario", "results_lock",
    "results_path", "scenario_dir", "simulation_file", "training_file", "tuning_file", "write_last_scenario",
    "AgentMeta", "AgentRecord", "RunRecord", "Signal", "SparseTransitions", "DEFAULT_METRIC_UNITS",
    "append_results", "list_runs", "read_metrics", "read_metrics_from", "read_run", "read_runs",
    "save_results", "write_metrics", "write_run", "DecisionMatrix",
    "agent_records", "list_agents", "read_agent", "read_agent_metas", "read_decision_matrices", "read_tables",
    "read_hyperparameters", "DEEP_AGENTS", "read_deep_runs", "deep_normaliser_file", "deep_policy_file", "deep_provenance_file",
    "read_training_curve", "write_agent", "write_training",
    "seed_dir", "seed_evaluation_file", "seed_training_file", "NotTuned", "read_tuning", "write_tuning",
    "copy_result",
]
