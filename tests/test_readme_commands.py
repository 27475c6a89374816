"""Every command and override the README shows, run end to end with tiny settings.

The Hydra apps run in this process through their console-script entry points (``main()`` with
``sys.argv``, as ``.venv/bin/lfud-run`` calls it): a subprocess would import torch and lerobot again
(~6 s each). ``tests/test_apps.py`` runs the console scripts themselves as subprocesses.

Each test's id is the README snippet it stands for; :data:`README_COVERAGE` maps every snippet of
README.md (fenced ``bash`` lines and inline commands/overrides, see :func:`readme_snippets`) to the
tests that run it, here or in another file, or says why it is not run.
:func:`test_every_readme_command_is_covered` fails when the README shows something that is not
in the table (or the table names a snippet or a test that no longer exists): add a test for it.

Tiny settings: one MCMC chain of 20 sweeps in this process, one replay trial in this process
(``replay.n_jobs=1``). A library learned that briefly usually replays nothing ("no demonstration
qualifies"), so the replay options run on the oracle library of ``tools/bench_replay.py --oracle``
(segments = the true phases), which succeeds and so goes through planning, IK and execution.
The whole file takes about 1.5 minutes on the shared 2-core machine; ``lfud-record`` (seven
simulated demonstrations, ~25 s) and ``tools/bench_kinematics.py`` (~13 s) are marked ``slow``.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
BIN = Path(sys.executable).parent
THIS = Path(__file__).name

#: One chain of 20 sweeps in this process: seconds, not the defaults' 10 x 1000.
TINY = ["segmenter.num_chains=1", "segmenter.num_iterations=20", "segmenter.n_jobs=1", "segmenter.progress=false"]
#: One novel configuration, replayed in this process.
ONE_TRIAL = ["replay.num_configs=1", "replay.n_jobs=1"]

APPS = {"lfud-run": "lfud.apps.run", "lfud-learn": "lfud.apps.learn", "lfud-replay": "lfud.apps.replay",
        "lfud-record": "lfud.apps.record", "lfud-viz": "lfud.apps.viz"}

# --------------------------------------------------------------------------------------------
# What the README shows, and which test runs it. "not run: ..." says why a snippet is not run.
# Tests of this file are named "test_x[id]"; of other files "test_file.py::test_x".
# --------------------------------------------------------------------------------------------
APPS_RUN = "test_apps.py::test_lfud_run_writes_the_documented_metrics"
RECORD = ("test_readme_lfud_record_perception_viz_and_overwrite", "test_apps.py::test_lfud_record_writes_a_dataset_lerobot_and_lfud_can_read")
README_COVERAGE: dict[str, tuple[str, ...] | str] = {
    # Quick start
    "tools/setup.sh && .venv/bin/lfud-run": (APPS_RUN, "test_readme_lfud_run[lfud-run]"),
    "tools/setup.sh && .venv/bin/python -m pytest": "not run: it is this suite (and tools/setup.sh builds the venv it runs in)",
    "tools/setup.sh": "not run: creates the virtual environment the tests run in",
    "LFUD_PYTHON=/path/to/python3.12": "not run: an input of tools/setup.sh",
    ".venv/bin/lfud-run": (APPS_RUN, "test_readme_lfud_run[lfud-run]"),
    "lfud-run": (APPS_RUN, "test_readme_lfud_run[lfud-run]"),
    "replay.num_configs=10": ("test_readme_lfud_run[replay.num_configs=10]",),
    "seed=3": ("test_readme_lfud_run[seed=3]",),
    "segmenter=arhmm": ("test_readme_lfud_run[segmenter=arhmm]",),
    "viz=rerun": ("test_readme_lfud_run[viz=rerun]", "test_readme_lfud_learn[viz=rerun]", "test_readme_lfud_replay[viz=rerun]", *RECORD[:1]),
    "segmenter.kappa=50": ("test_readme_lfud_run[segmenter.kappa=50]",),
    "lfud-replay library=...": ("test_readme_lfud_replay[perception=ground_truth]", APPS_RUN),
    ".venv/bin/python tools/bench_metaworld.py --out /tmp/bench_mw": ("test_readme_tool_runs[bench_metaworld.py]",),
    "tools/bench_metaworld.py --out /tmp/bench_mw --tasks pick-place-v3 assembly-v3 bin-picking-v3 hammer-v3 basketball-v3 disassemble-v3": ("test_readme_tool_runs[bench_metaworld.py]",),
    "HYDRA_FULL_ERROR=1": ("test_apps.py::test_a_user_error_is_one_line_naming_the_setting",),
    ".venv/bin/lfud-record robot=metaworld task=metaworld task.name=pick-place-v3 num_demonstrations=10 output=data/pick-place":
        ("test_readme_metaworld_record_then_run",),
    ".venv/bin/lfud-run robot=metaworld task=metaworld task.name=pick-place-v3 dataset.root=data/pick-place": ("test_readme_metaworld_record_then_run",),
    "robot=metaworld": ("test_readme_metaworld_record_then_run", "test_readme_config_options_compose[robot=metaworld]"),
    "robot=metaworld task=metaworld": ("test_readme_metaworld_record_then_run",),
    "task=": ("test_readme_metaworld_record_then_run", "test_readme_config_options_compose[task=whiteboard_survey]"),
    "task=whiteboard_survey": ("test_readme_config_options_compose[task=whiteboard_survey]",),
    "task.demonstrator.time_scale=0.8": ("test_task.py::test_task_yaml_builds_the_plugin_and_its_demonstrator", *RECORD[:1]),
    "lfud-convert --robot my_arm.yaml": ("test_convert.py::test_a_robot_of_ones_own_description_file_converts",),
    # Errors, overwriting and files you are handed
    "segmenter.seed=5": ("test_apps.py::test_a_plugins_own_seed_wins_over_the_runs_seed", "test_apps.py::test_learn_json_records_the_seed_the_segmenter_used"),
    "overwrite=true": ("test_outputs.py::test_an_earlier_run_folder_is_refused_unless_overwrite_and_then_replaced_whole", *RECORD[:1],
                       "test_viz.py::test_a_recording_replaces_only_an_earlier_recording_and_only_when_complete"),
    "hydra.run.dir=": ("test_apps.py::test_outputs_that_must_not_or_cannot_be_written_are_one_line_before_the_work",),
    "lfud-viz output=...": ("test_viz.py::test_lfud_viz_refuses_an_existing_output_before_loading",),
    "dataset.episodes=[...]": ("test_convert.py::test_labels_for_other_episodes_than_the_datasets_are_refused",),
    "+segmentr.num_chains=3": ("test_apps.py::test_a_misspelled_top_level_key_is_named_even_as_an_addition",),
    "+key=value": ("test_apps.py::test_a_misspelled_option_beside_additions_and_deletions_gets_the_closest_option",),
    "overwrite=no": ("test_apps.py::test_outputs_that_must_not_or_cannot_be_written_are_one_line_before_the_work",),
    ".venv/bin/lfud-learn dataset=lerobot dataset.root=my_lerobot_dataset hydra.run.dir=outputs/my_lerobot_learn": ("test_foreign_dataset.py::test_the_readme_commands_label_a_lerobot_dataset_recorded_elsewhere",),
    ".venv/bin/lfud-label-dataset my_lerobot_dataset --labels outputs/my_lerobot_learn/segmentation.npz --output my_lerobot_labelled --names skill_names.yaml": ("test_foreign_dataset.py::test_the_readme_commands_label_a_lerobot_dataset_recorded_elsewhere",),
    "dataset=lerobot": ("test_foreign_dataset.py::test_the_readme_commands_label_a_lerobot_dataset_recorded_elsewhere",),
    "dataset.robot=": ("test_foreign_dataset.py::test_the_readme_mapping_overrides_compose_and_read",),
    "dataset.ee_pose=": ("test_foreign_dataset.py::test_the_readme_mapping_overrides_compose_and_read",),
    "dataset.true_phase=": ("test_foreign_dataset.py::test_the_readme_mapping_overrides_compose_and_read", "test_foreign_dataset.py::test_metaworld_as_lerobot_presents_it"),
    "dataset=lerobot_metaworld": ("test_foreign_dataset.py::test_metaworld_as_lerobot_presents_it",),
    "preprocess.rate_hz=null": ("test_foreign_dataset.py::test_metaworld_as_lerobot_presents_it",),
    ".venv/bin/python tools/bench_label_foreign.py --seeds 3 --metaworld-episodes 10": ("test_readme_commands.py::test_readme_tool_help[bench_label_foreign.py]",),
    ".venv/bin/lfud-generate library=outputs/run/library output=data/whiteboard_generated num_episodes=1000": ("test_generate.py::test_the_dataset_opens_with_lerobot_and_holds_every_documented_feature", "test_generate.py::test_a_killed_run_resumes_keeping_its_committed_episodes"),
    ".venv/bin/lfud-generate library=outputs/run/library output=data/whiteboard_generated num_episodes=1000 resume=true": ("test_generate.py::test_a_killed_run_resumes_keeping_its_committed_episodes",),
    ".venv/bin/lfud-generate dataset=whiteboard_survey output=data/whiteboard_generated num_episodes=1000": ("test_generate.py::test_metaworld_learning_first_from_a_dataset",),
    "lfud-run hydra.run.dir=outputs/run": ("test_apps.py::test_lfud_run_writes_the_documented_metrics",),
    "lfud-generate": ("test_generate.py::test_a_killed_run_resumes_keeping_its_committed_episodes",),
    "dataset=": ("test_generate.py::test_metaworld_learning_first_from_a_dataset", "test_generate.py::test_no_library_and_no_dataset_is_one_line_naming_both"),
    "resume=true": ("test_generate.py::test_a_killed_run_resumes_keeping_its_committed_episodes",),
    "n_jobs=2": ("test_generate.py::test_a_killed_run_resumes_keeping_its_committed_episodes",),
    "robot=metaworld task=metaworld task.name=pick-place-v3": ("test_generate.py::test_metaworld_learning_first_from_a_dataset",),
    "camera.fps=10": ("test_generate.py::test_the_dataset_opens_with_lerobot_and_holds_every_documented_feature",),
    "camera.fps=null": ("test_generate.py::test_the_dataset_opens_with_lerobot_and_holds_every_documented_feature",),
    "fps=": ("test_generate.py::test_the_dataset_opens_with_lerobot_and_holds_every_documented_feature",),
    ".venv/bin/python tools/bench_generate.py --episodes 1000 --n-jobs 2 --output /tmp/gen1000/dataset --name generate_benchmark_1000": ("test_readme_commands.py::test_readme_tool_help[bench_generate.py]",),
    ".venv/bin/python tools/bench_generate.py --episodes 100 --n-jobs 2 --output /tmp/gen100/dataset --name generate_benchmark_100": ("test_readme_commands.py::test_readme_tool_help[bench_generate.py]",),
    "tools/bench_segmentation_panel.py": ("test_readme_commands.py::test_readme_tool_help[bench_segmentation_panel.py]",),
    ".venv/bin/python tools/bench_segmentation_panel.py --seeds 2 --chains 4 --iterations 500": ("test_readme_commands.py::test_readme_tool_help[bench_segmentation_panel.py]",),
    "preprocess.examples_rate_hz=null": ("test_readme_lfud_learn[preprocess.examples_rate_hz=null]", "test_examples_rate.py::test_examples_at_the_segmentation_rate_are_the_segmentation_steps"),
    "frames.pool_unclustered=false": ("test_readme_lfud_learn[frames.pool_unclustered=false]", "test_frames.py::test_pooled_clusters_give_a_frame_to_a_label_seen_once"),
    "preprocess.gripper_boundaries=false": ("test_readme_lfud_learn[preprocess.gripper_boundaries=false]", "test_segmentation.py::test_split_at_gripper_events_cuts_a_segment_through_a_grasp_and_shares_the_new_label"),
    "preprocess.segment_orientation=null": ("test_preprocess.py::test_the_segmenter_sees_no_orientation_the_robot_holds",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --seeds 5 --chains 10 --iterations 1000 --models bparhmm arhmm bparhmm_mocap6 bparhmm_niekum2013 --tag _standardized": ("test_readme_commands.py::test_readme_tool_help[bench_mocap6.py]",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --seeds 5 --chains 10 --iterations 1000 --models bparhmm --tag _fullcov": ("test_readme_commands.py::test_readme_tool_help[bench_mocap6.py]",),
    "segmenter.include_junction_differences=false": ("test_readme_lfud_learn[segmenter.include_junction_differences=false]",),
    "segmenter.sample_sigma_scale=true": ("test_readme_lfud_learn[segmenter.sample_sigma_scale=true]",),
    "segmenter.junction_pairs=all": ("test_readme_lfud_learn[segmenter.junction_pairs=all]",),
    "segmenter.chain_selection=log_joint": ("test_readme_lfud_learn[segmenter.chain_selection=log_joint]",),
    "segmenter.chain_selection=aligned_majority": ("test_readme_lfud_learn[segmenter.chain_selection=aligned_majority]",),
    "segmenter.sigma_shrinkage=ledoit_wolf": ("test_readme_lfud_learn[segmenter.sigma_shrinkage=ledoit_wolf]",),
    "segmenter.sample_sigma_shrinkage=true": ("test_readme_lfud_learn[segmenter.sample_sigma_shrinkage=true]",),
    "segmenter.chain_selection=min_expected_hamming": ("test_readme_lfud_learn[segmenter.chain_selection=min_expected_hamming]",),
    ".venv/bin/python tools/bench_pick_rules.py --combine tools/results/pick_rules_deciding.json tools/results/pick_rules_rest_nosynthetic.json "
    "tools/results/pick_rules_synthar.json tools/results/pick_rules_feat_creation.json --tag _panel": (
        "test_readme_commands.py::test_readme_tool_help[bench_pick_rules.py]",
        "test_pick_rules_tool.py::test_combine_takes_the_sets_every_model_was_scored_on_and_refuses_other_protocols"),
    "segmenter.chain_selection=log_likelihood": ("test_readme_lfud_learn[segmenter.chain_selection=log_likelihood]",),
    ".venv/bin/python tools/bench_segmentation_panel.py --seeds 4 --chains 4 --iterations 500 --tag _joint_4seeds": (
        "test_readme_commands.py::test_readme_tool_help[bench_segmentation_panel.py]",
        "test_segmentation_panel_tool.py::test_reuse_keys_rows_by_set_steps_config_and_overrides_seed_by_seed_and_refuses_other_chains"),
    ".venv/bin/python tools/bench_pick_rules.py --set sigma_shrinkage=ledoit_wolf --tag _ledoit_wolf": (
        "test_readme_commands.py::test_readme_tool_help[bench_pick_rules.py]", "test_pick_rules_tool.py::test_other_losses_and_a_candidate_join_a_tiny_run"),
    ".venv/bin/python tools/bench_segmentation_panel.py --sets mocap6 metaworld metaworld_raw --metaworld-tasks hammer-v3 --seeds 8 --chains 10 "
    "--iterations 500 --set sample_sigma_shrinkage=true --reuse tools/results/segmentation_panel_misses_hyperpriors.json --tag _misses_sampled_shrinkage": (
        "test_readme_commands.py::test_readme_tool_help[bench_segmentation_panel.py]",
        "test_segmentation_panel_tool.py::test_a_row_keeps_the_sampled_hyperparameters_at_the_last_sweep"),
    ".venv/bin/python tools/bench_segmentation_panel.py --sets metaworld metaworld_raw --metaworld-tasks hammer-v3 --seeds 16 --chains 10 --iterations 500 "
    "--reuse tools/results/segmentation_panel_misses_hyperpriors.json --tag _hammer_16seeds": (
        "test_readme_commands.py::test_readme_tool_help[bench_segmentation_panel.py]",
        "test_segmentation_panel_tool.py::test_reuse_keys_rows_by_set_steps_config_and_overrides_seed_by_seed_and_refuses_other_chains"),
    ".venv/bin/python tools/bench_pick_rules.py --other-losses --tag _other_losses": (
        "test_readme_commands.py::test_readme_tool_help[bench_pick_rules.py]", "test_pick_rules_tool.py::test_other_losses_and_a_candidate_join_a_tiny_run"),
    ".venv/bin/python tools/bench_pick_rules.py --sets mocap6 metaworld metaworld_raw --metaworld-tasks hammer-v3 box-close-v3 stick-push-v3 --tag _deciding": (
        "test_readme_commands.py::test_readme_tool_help[bench_pick_rules.py]", "test_pick_rules_tool.py::test_a_tiny_run_reproduces_the_segmenters_own_pick"),
    "segmenter.standardize=false": ("test_segmenter_units.py::test_the_readme_override_turns_standardisation_off",),
    "segmenter.anneal=linear": ("test_plugins.py::test_a_constructor_option_a_yaml_leaves_out_is_overridden_without_a_plus",),
    "lfud-learn": ("test_readme_lfud_learn[segmenter=bparhmm_mocap6]", "test_readme_conversion_tools_chain"),
    "lfud-replay": ("test_readme_lfud_replay[perception=ground_truth]",),
    "replay.n_jobs=2": (APPS_RUN,),  # the default: lfud-run there replays its 2 trials in 2 workers
    "replay.n_jobs=1": ("test_readme_lfud_run[lfud-run]",),
    ".venv/bin/python -m pytest -m slow": "not run: runs this suite's slow tests",
    # Pipeline / plugins
    "robot=mujoco": ("test_readme_config_options_compose[robot=mujoco]",),
    "policy=dmp": ("test_readme_config_options_compose[policy=dmp]",),
    "lfud-record": RECORD,
    "lfud-viz": ("test_readme_lfud_viz[lfud-viz]",),
    "python: from lfud.plugins.segmenters.bparhmm import BPARHMM": ("test_readme_python_segmenter_without_hydra",),
    "toml: [project.entry-points.\"lfud.segmenters\"]": ("test_plugins.py::test_entry_point_plugin_is_selectable_on_the_command_line",),
    "lfud-learn segmenter=hsmm segmenter.some_arg=3": ("test_plugins.py::test_entry_point_plugin_is_selectable_on_the_command_line",),
    # Datasets
    "overwrite=True": ("test_dataset.py::test_overwrite_replaces_only_a_dataset_never_a_users_folder",),
    "output=.": ("test_dataset.py::test_overwrite_replaces_only_a_dataset_never_a_users_folder",),
    ".venv/bin/python -m lerobot.scripts.lerobot_dataset_viz --repo-id lfud/demonstrations --root datasets/whiteboard_survey "
    "--episode-index 0 --save 1 --output-dir /tmp/viz": ("test_readme_lerobot_dataset_viz",),
    # Segmentation
    "segmenter=bparhmm": ("test_readme_lfud_run[lfud-run]",),
    "segmenter=bparhmm_niekum2013": ("test_readme_lfud_learn[segmenter=bparhmm_niekum2013]",),
    "segmenter=bparhmm_mocap6": ("test_readme_lfud_learn[segmenter=bparhmm_mocap6]",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --seeds 5 --chains 10 --iterations 1000 --models bparhmm arhmm bparhmm_mocap6":
        ("test_readme_tool_help[bench_mocap6.py]",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --models bparhmm_niekum2013 --keep": ("test_readme_tool_help[bench_mocap6.py]",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --models bparhmm_mocap6 --set unique_z_moves=true "
    "split_merge_selection=split_bias_marglik --tag _hughes_moves": ("test_readme_tool_help[bench_mocap6.py]",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --models bparhmm_mocap6 --set kappa_prior_shape=100 "
    "kappa_prior_rate=1 --tag _sticky_kappa_prior": ("test_readme_tool_help[bench_mocap6.py]",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --seeds 2 --iterations 3000 --models bparhmm_mocap6 bparhmm "
    "--tag _iterations3000": ("test_readme_tool_help[bench_mocap6.py]",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --seeds 2 --iterations 10000 --models bparhmm_mocap6 "
    "--tag _iterations10000": ("test_readme_tool_help[bench_mocap6.py]",),
    ".venv/bin/python tools/bench_mocap6.py ../shared/benchmarks/mocap6 --models bparhmm --set ar_order=2 --tag _ar_order2":
        ("test_readme_tool_help[bench_mocap6.py]",),
    ".venv/bin/python tools/bench_whiteboard_segmentation.py --seeds 50 --tag _50seeds": ("test_readme_tool_help[bench_whiteboard_segmentation.py]",),
    ".venv/bin/python tools/bench_whiteboard_segmentation.py --seeds 50 --tag _50seeds_fullcov": ("test_readme_tool_help[bench_whiteboard_segmentation.py]",),
    ".venv/bin/python tools/bench_chain_search.py --seeds 2 --chains 4 --iterations 500 --metaworld-tasks hammer-v3 box-close-v3 stick-push-v3 --score-picks-of bparhmm_niekum2013 arhmm --variant uniquez:unique_z_moves=true": (
        "test_readme_tool_help[bench_chain_search.py]", "test_chain_search_tool.py::test_a_tiny_run_keeps_every_chain_and_picks_by_each_rule"),
    ".venv/bin/python tools/bench_segmentation_panel.py --seeds 4 --chains 10 --iterations 500 --reuse tools/results/segmentation_panel_deciding_10chains.json tools/results/segmentation_panel_rest_10chains_4seeds.json --tag _10chains_4seeds": (
        "test_readme_tool_help[bench_segmentation_panel.py]",),
    ".venv/bin/python tools/bench_synthetic.py --seeds 2 --chains 2 --iterations 300": ("test_readme_tool_help[bench_synthetic.py]",),
    ".venv/bin/python tools/bench_segmenter_speed.py": ("test_readme_tool_help[bench_segmenter_speed.py]",),
    # Skills, frames and replay
    "frames=endpoint_cluster": ("test_readme_lfud_run[lfud-run]", "test_readme_config_options_compose[frames=endpoint_cluster]"),
    "frames=endpoint_variance": ("test_readme_lfud_learn[frames=endpoint_variance]",),
    "tools/bench_dmp.py": ("test_readme_tool_runs[bench_dmp.py]",),
    "replay.translation_only=true": ("test_readme_lfud_replay[replay.translation_only=true]",),
    "replay.demo_attempts=1": ("test_readme_lfud_replay[replay.demo_attempts=1 replay.hold_failed_goals=false]",),
    "replay.hold_failed_goals=false": ("test_readme_lfud_replay[replay.demo_attempts=1 replay.hold_failed_goals=false]",),
    "replay.demo_attempts=1 replay.hold_failed_goals=false": ("test_readme_lfud_replay[replay.demo_attempts=1 replay.hold_failed_goals=false]",),
    "lfud-replay library=<run>/library replay.num_configs=20 replay.n_jobs=1|2": ("test_readme_lfud_replay[perception=ground_truth]", APPS_RUN),
    ".venv/bin/lfud-replay library=outputs/<run>/library perception=ground_truth": ("test_readme_lfud_replay[perception=ground_truth]",),
    "lfud-replay library=<run>/library perception=ground_truth": ("test_readme_lfud_replay[perception=ground_truth]",),
    ".venv/bin/lfud-run segmenter=arhmm perception=ground_truth": ("test_readme_lfud_run[segmenter=arhmm perception=ground_truth]",),
    ".venv/bin/python tools/bench_replay.py --oracle perception=ground_truth": ("test_readme_lfud_replay[perception=ground_truth]",),
    ".venv/bin/python tools/bench_replay.py --oracle perception=aruco": ("test_readme_lfud_replay[perception=aruco]",),
    ".venv/bin/lfud-run preprocess.smoothing_radius=3 seed=4 replay.num_configs=30 replay.config_seed=5000 perception=ground_truth":
        ("test_readme_lfud_run[validation configurations]",),
    # The simulated task
    ".venv/bin/python tools/render_scene.py": ("test_readme_tool_runs[render_scene.py]",),
    ".venv/bin/lfud-record output=datasets/whiteboard_survey overwrite=true": RECORD,
    ".venv/bin/python tools/bench_simulation.py": ("test_readme_tool_help[bench_simulation.py]",),
    # Kinematics and preprocessing
    ".venv/bin/python tools/bench_kinematics.py": ("test_readme_tool_runs[bench_kinematics.py]",),
    "preprocess=niekum2013": ("test_readme_lfud_learn[preprocess=niekum2013]",),
    # Perception
    "perception=aruco": ("test_readme_lfud_run[lfud-run]", "test_readme_lfud_replay[perception=aruco]"),
    "perception=ground_truth": ("test_readme_lfud_replay[perception=ground_truth]",),
    ".venv/bin/python tools/bench_perception.py": ("test_readme_tool_runs[bench_perception.py]",),
    # Conversion tools
    ".venv/bin/lfud-convert tools/examples/recordings --objects tools/examples/recordings/objects.yaml --output my_dataset":
        ("test_readme_conversion_tools_chain",),
    ".venv/bin/lfud-learn dataset.root=my_dataset hydra.run.dir=outputs/my_dataset_learn": ("test_readme_conversion_tools_chain",),
    ".venv/bin/lfud-label-dataset my_dataset --labels outputs/my_dataset_learn/segmentation.npz --output my_dataset_labelled":
        ("test_readme_conversion_tools_chain",),
    ".venv/bin/lfud-export-skills my_dataset --labels outputs/my_dataset_learn/segmentation.npz --output my_skills": ("test_readme_conversion_tools_chain",),
    "lfud-learn dataset.root=...": ("test_readme_conversion_tools_chain",),
    "lfud-convert": ("test_readme_conversion_tools_chain", "test_convert.py::test_cli_user_error_is_one_line_with_status_2"),
    "lfud-label-dataset": ("test_readme_conversion_tools_chain", "test_convert.py::test_clis_export_and_label_from_a_segmentation_file"),
    "lfud-export-skills": ("test_readme_conversion_tools_chain", "test_convert.py::test_clis_export_and_label_from_a_segmentation_file"),
    # Visual debugging with rerun
    "viz.spawn=true": ("test_viz.py::test_spawning_the_viewer_without_a_display_is_a_clear_error",),
    "viz=none": ("test_readme_lfud_run[lfud-run]", "test_viz.py::test_null_visualizer_has_the_same_methods_and_never_imports_rerun"),
    "learn_dir=outputs/<run>": ("test_readme_lfud_viz[lfud-viz learn_dir=...]",),
    ".venv/bin/lfud-viz": ("test_readme_lfud_viz[lfud-viz]",),
    ".venv/bin/lfud-viz learn_dir=outputs/<date>/<time> spawn=true": ("test_readme_lfud_viz[lfud-viz learn_dir=...]",
                                                                      "test_viz.py::test_spawning_the_viewer_without_a_display_is_a_clear_error"),
    ".venv/bin/rerun outputs/<date>/<time>/lfud.rrd": ("test_readme_lfud_replay[viz=rerun]",),  # `rerun rrd verify`: the viewer loads it
    ".venv/bin/python tools/render_rerun_screenshot.py": ("test_readme_tool_runs[render_rerun_screenshot.py --contents-only]",),
    # Hyperparameter sweeps
    "lfud-sweep-collect": ("test_readme_multirun_sweep_collect_and_plot",),
    ".venv/bin/lfud-run --multirun segmenter=bparhmm,arhmm seed=0,1,2": ("test_readme_multirun_sweep_collect_and_plot",),
    "segmenter=bparhmm,arhmm": ("test_readme_multirun_sweep_collect_and_plot",),
    "seed=0,1,2": ("test_readme_multirun_sweep_collect_and_plot",),
    "n_jobs=1": ("test_readme_lfud_run[lfud-run]",),
    ".venv/bin/lfud-run --multirun hydra/launcher=joblib hydra.launcher.n_jobs=2 segmenter=bparhmm,arhmm seed=0,1,2 segmenter.n_jobs=1 replay.n_jobs=1":
        ("test_readme_launchers_compose[joblib]", "test_sweeps.py::test_lfud_run_joblib_sweep_with_a_failing_job_keeps_the_others"),
    ".venv/bin/lfud-run --multirun hydra/launcher=joblib_2 segmenter=bparhmm,arhmm seed=0,1,2 segmenter.n_jobs=1 replay.n_jobs=1":
        ("test_readme_launchers_compose[joblib_2]",),
    ".venv/bin/lfud-run +sweep=example hydra/launcher=joblib_2": ("test_readme_example_sweep_runs", "test_readme_launchers_compose[joblib_2]"),
    ".venv/bin/lfud-run +sweep=example seed=0": ("test_readme_example_sweep_runs", "test_sweeps.py::test_example_sweep_config_composes"),
    ".venv/bin/lfud-run +sweep=example hydra/launcher=slurm hydra.launcher.partition=cpu": ("test_readme_launchers_compose[slurm]",),
    ".venv/bin/lfud-run --multirun hydra/launcher=submitit_slurm hydra.launcher.partition=cpu hydra.launcher.timeout_min=60 "
    "hydra.launcher.cpus_per_task=2 hydra.launcher.mem_gb=8 hydra.launcher.array_parallelism=64 segmenter=bparhmm,arhmm seed='range(0,20)'":
        ("test_readme_launchers_compose[submitit_slurm]",),
    "hydra/launcher=submitit_local": ("test_readme_launchers_compose[submitit_local]", "test_sweeps.py::test_lfud_run_sweep_other_launchers_keep_the_others"),
    ".venv/bin/lfud-sweep-collect multirun/2026-12-13/14-55-00 --plot segmenter.num_iterations --hue segmenter --y replay.success_rate":
        ("test_readme_multirun_sweep_collect_and_plot", "test_sweeps.py::test_cli_writes_tables_and_plot_and_reports_failed_jobs"),
    "n=": "not an override: the plot's label of a point with fewer jobs",
    "segmenter.num_iterations=10,30,100,300": ("test_readme_multirun_sweep_collect_and_plot",),
    ".venv/bin/python tools/plot_sweep.py": ("test_readme_multirun_sweep_collect_and_plot",),  # --collect-only; the full sweep takes 390 s
}


# --------------------------------------------------------------------------------------------
# Running the apps and tools in this process
# --------------------------------------------------------------------------------------------
def run_app(app: str, *args: str) -> None:
    """``app`` (e.g. ``lfud-run``) with command-line ``args``, as its console script runs it."""
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()  # a previous in-process run (or compose) leaves Hydra initialised
    main = importlib.import_module(APPS[app]).main
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", [app, *args])
        main()


def run_tool(script: str, *args: str) -> int:
    """``python tools/<script> args`` in this process; its exit status."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", [str(REPO / "tools" / script), *args])
        try:
            runpy.run_path(str(REPO / "tools" / script), run_name="__main__")
        except SystemExit as exit_:
            return 0 if exit_.code is None else int(exit_.code) if isinstance(exit_.code, int) else 1
    return 0


def read_recording(path: Path) -> dict[str, dict[str, list]]:
    """Columns (as Python lists) per entity path of an ``.rrd`` file (tests/test_viz.py's reader)."""
    from test_viz import read_rows

    return read_rows(path)[2]


def rerun_loads(path: Path, tmp_path: Path) -> None:
    """The rerun viewer's own loader accepts ``path`` (``rerun rrd verify``; ``rerun <file>`` opens it)."""
    env = {**os.environ, "HOME": str(tmp_path), "XDG_CONFIG_HOME": str(tmp_path / ".config"), "XDG_DATA_HOME": str(tmp_path / ".local")}
    done = subprocess.run([str(BIN / "rerun"), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0 and "verified without error" in done.stdout + done.stderr, done.stdout + done.stderr


@pytest.fixture
def rerun_on(monkeypatch):
    monkeypatch.delenv("RERUN", raising=False)  # conftest turns rerun off for the other tests


@pytest.fixture(scope="module")
def oracle_library(tmp_path_factory) -> Path:
    """A library segmented by the true phases: ``tools/bench_replay.py --oracle perception=ground_truth`` (one trial)."""
    out = tmp_path_factory.mktemp("oracle")
    status = run_tool("bench_replay.py", "--oracle", f"--library-out={out / 'library'}", f"--out={out / 'bench.json'}", "perception=ground_truth", *ONE_TRIAL)
    assert status == 0
    bench = json.loads((out / "bench.json").read_text())
    assert bench["segmenter"] == "oracle" and bench["metrics"]["replay.successes"] == 1, bench["metrics"]["replay.per_trial"]
    return out / "library"


@pytest.fixture(scope="module")
def learned_run(tmp_path_factory) -> Path:
    """An ``lfud-learn`` output directory (the default BP-AR-HMM, tiny) of the embedded dataset."""
    out = tmp_path_factory.mktemp("learn") / "run"
    run_app("lfud-learn", *TINY, f"hydra.run.dir={out}")
    return out


# --------------------------------------------------------------------------------------------
# lfud-run, lfud-learn, lfud-replay, lfud-viz, lfud-record
# --------------------------------------------------------------------------------------------
RUN_CASES = {  # id: (overrides, check of the run folder)
    "lfud-run": ([], lambda out, learn, metrics: learn["segmenter"]["_target_"].endswith("bparhmm.BPARHMM")),
    "replay.num_configs=10": (["replay.num_configs=2", "replay.n_jobs=1"], lambda out, learn, metrics: metrics["replay.trials"] == 2),
    "seed=3": (["seed=3"], lambda out, learn, metrics: learn["seed"] == 3),
    "segmenter=arhmm": (["segmenter=arhmm", "segmenter.num_states=8"], lambda out, learn, metrics: learn["segmenter"]["_target_"].endswith("arhmm.ARHMM")),
    "segmenter.kappa=50": (["segmenter.kappa=50"], lambda out, learn, metrics: learn["segmenter"]["kappa"] == 50),
    "viz=rerun": (["viz=rerun"], lambda out, learn, metrics: (out / "lfud.rrd").is_file()),
    "segmenter=arhmm perception=ground_truth": (["segmenter=arhmm", "segmenter.num_states=8", "perception=ground_truth"],
                                                lambda out, learn, metrics: metrics["replay.trials"] == 1),
    "validation configurations": (["preprocess.smoothing_radius=3", "seed=4", "replay.config_seed=5000", "perception=ground_truth"],
                                  lambda out, learn, metrics: learn["preprocess"]["smoothing_radius"] == 3
                                  and metrics["replay.per_trial"][0]["config"] == "sampled_5000"),
}


@pytest.mark.parametrize("case", list(RUN_CASES), ids=list(RUN_CASES))
def test_readme_lfud_run(case, tmp_path, rerun_on, capsys):
    overrides, check = RUN_CASES[case]
    out = tmp_path / "run"
    run_app("lfud-run", *TINY, *ONE_TRIAL, *overrides, f"hydra.run.dir={out}")
    assert "novel configurations succeeded" in capsys.readouterr().out
    learn, metrics = json.loads((out / "learn.json").read_text()), json.loads((out / "metrics.json").read_text())
    assert check(out, learn, metrics), case
    if case == "viz=rerun":  # it crashed after replay (issue 16): the trial must be in the recording
        columns = read_recording(out / "lfud.rrd")
        outcome = columns["/replay/000_sampled_1000/outcome"]["TextLog:text"][0][0]
        assert outcome.startswith(("success", "FAILED")) and "/demos/0/series/x" in columns and "/sampler/chain_0" in columns


LEARN_CASES = {
    "segmenter=bparhmm_mocap6": (["segmenter=bparhmm_mocap6"], lambda learn: learn["segmenter"]["dof_offset"] == 6),
    "segmenter=bparhmm_niekum2013": (["segmenter=bparhmm_niekum2013"], lambda learn: learn["segmenter"]["_target_"].endswith("BPARHMM")),
    "frames=endpoint_variance": (["frames=endpoint_variance"], lambda learn: learn["num_labels"] > 0),
    "preprocess=niekum2013": (["preprocess=niekum2013"], lambda learn: learn["preprocess"]["smoothing_radius"] == 10),
    "viz=rerun": (["viz=rerun"], None),
    "preprocess.examples_rate_hz=null": (["preprocess.examples_rate_hz=null"], lambda learn: learn["preprocess"]["examples_rate_hz"] is None),
    "frames.pool_unclustered=false": (["frames.pool_unclustered=false"], lambda learn: learn["frames"]["pool_unclustered"] is False),
    "preprocess.gripper_boundaries=false": (["preprocess.gripper_boundaries=false"], lambda learn: learn["preprocess"]["gripper_boundaries"] is False),
    "segmenter.include_junction_differences=false": (["segmenter.include_junction_differences=false"],
                                                     lambda learn: learn["segmenter"]["include_junction_differences"] is False),
    "segmenter.sample_sigma_scale=true": (["segmenter.sample_sigma_scale=true"], lambda learn: learn["segmenter"]["sample_sigma_scale"] is True),
    "segmenter.junction_pairs=all": (["segmenter.junction_pairs=all"], lambda learn: learn["segmenter"]["junction_pairs"] == "all"),
    "segmenter.sigma_shrinkage=ledoit_wolf": (["segmenter.sigma_shrinkage=ledoit_wolf"], lambda learn: learn["segmenter"]["sigma_shrinkage"] == "ledoit_wolf"),
    "segmenter.sample_sigma_shrinkage=true": (["segmenter.sample_sigma_shrinkage=true"], lambda learn: learn["segmenter"]["sample_sigma_shrinkage"] is True),
    "segmenter.chain_selection=log_joint": (["segmenter.chain_selection=log_joint"], lambda learn: learn["segmenter"]["chain_selection"] == "log_joint"),
    "segmenter.chain_selection=aligned_majority": (["segmenter.chain_selection=aligned_majority"],
                                                   lambda learn: learn["segmenter"]["chain_selection"] == "aligned_majority"),
    "segmenter.chain_selection=min_expected_hamming": (["segmenter.chain_selection=min_expected_hamming"],
                                                       lambda learn: learn["segmenter"]["chain_selection"] == "min_expected_hamming"),
    "segmenter.chain_selection=log_likelihood": (["segmenter.chain_selection=log_likelihood"],
                                                 lambda learn: learn["segmenter"]["chain_selection"] == "log_likelihood"),
}


@pytest.mark.parametrize("case", list(LEARN_CASES), ids=list(LEARN_CASES))
def test_readme_lfud_learn(case, tmp_path, rerun_on):
    overrides, check = LEARN_CASES[case]
    out = tmp_path / "learn"
    run_app("lfud-learn", *TINY, *overrides, f"hydra.run.dir={out}")
    learn = json.loads((out / "learn.json").read_text())
    assert (out / "library" / "library.json").is_file() and (out / "segmentation.npz").is_file()
    if check is not None:
        assert check(learn), case
    else:
        columns = read_recording(out / "lfud.rrd")
        assert {"/demos/6/series/gripper", "/demos/6/skill", "/sampler/chain_0"} <= set(columns)


REPLAY_CASES = {
    "perception=ground_truth": ["perception=ground_truth"],
    "perception=aruco": ["perception=aruco"],
    "replay.demo_attempts=1 replay.hold_failed_goals=false": ["replay.demo_attempts=1", "replay.hold_failed_goals=false"],
    "replay.translation_only=true": ["replay.translation_only=true"],
    "viz=rerun": ["viz=rerun"],
}


@pytest.mark.parametrize("case", list(REPLAY_CASES), ids=list(REPLAY_CASES))
def test_readme_lfud_replay(case, oracle_library, tmp_path, rerun_on):
    out = tmp_path / "replay"
    run_app("lfud-replay", f"library={oracle_library}", *ONE_TRIAL, *REPLAY_CASES[case], f"hydra.run.dir={out}")
    trial = json.loads((out / "replay.json").read_text())["replay.per_trial"][0]
    assert trial["chosen_demo"] is not None, trial  # it planned: the option's code ran
    if case == "perception=ground_truth":
        assert trial["success"], trial  # the oracle library succeeds here (README: 100 / 100)
    if case == "viz=rerun":
        columns = read_recording(out / "lfud.rrd")
        trial_path = "000_sampled_1000"
        assert columns[f"/replay/{trial_path}/outcome"]["TextLog:text"][0][0].startswith("success")
        goals = columns[f"/world/replay/{trial_path}/goals"]["Points3D:positions"][0]
        examples = columns[f"/world/replay/{trial_path}/examples"]["LineStrips3D:strips"][0]
        assert len(goals) == len(examples) > 0  # one re-targeted goal per replayed example of the chosen demonstration
        assert len(columns[f"/world/replay/{trial_path}/checkboxes"]["LineStrips3D:strips"][0]) == 3
        rerun_loads(out / "lfud.rrd", tmp_path)


VIZ_CASES = ["lfud-viz", "lfud-viz learn_dir=..."]


@pytest.mark.parametrize("case", VIZ_CASES, ids=VIZ_CASES)
def test_readme_lfud_viz(case, request, tmp_path, rerun_on, capsys):
    args = [f"learn_dir={request.getfixturevalue('learned_run')}"] if "learn_dir" in case else []
    run_app("lfud-viz", *args, f"hydra.run.dir={tmp_path / 'viz'}")
    assert "recording written to" in capsys.readouterr().out
    columns = read_recording(tmp_path / "viz" / "lfud.rrd")
    assert {"/demos/0/series/x", "/camera/demo_0/rgb"} <= set(columns)
    assert ("/demos/0/skill" in columns) == ("learn_dir" in case)  # segments by skill only with a learned run


@pytest.mark.slow
def test_readme_lfud_record_perception_viz_and_overwrite(tmp_path, rerun_on, capsys):
    """``lfud-record output=... overwrite=true`` (with ground-truth perception and a recording); ~50 s."""
    from lfud.dataset import load_demonstrations

    out = tmp_path / "whiteboard_survey"
    run_app("lfud-record", f"output={out}", "task.demonstrator.time_scale=0.5", "perception=ground_truth", "viz=rerun", f"hydra.run.dir={tmp_path / 'rec'}")
    assert len(load_demonstrations(out)) == 7
    assert "/camera/demo_6/rgb" in read_recording(tmp_path / "rec" / "lfud.rrd")
    run_app("lfud-record", f"output={out}", "overwrite=true", "task.demonstrator.time_scale=0.5", f"hydra.run.dir={tmp_path / 'rec2'}")
    assert f"dataset written to {out}" in capsys.readouterr().out and len(load_demonstrations(out)) == 7


# --------------------------------------------------------------------------------------------
# Config options and launchers that cannot (or need not) run here: they compose
# --------------------------------------------------------------------------------------------
def test_readme_metaworld_record_then_run(tmp_path, capsys):
    """The README's MetaWorld pair, tiny: two demonstrations of the expert, then learning (one short chain)
    and one trial judged by MetaWorld's success signal; the dataset is the Sawyer's, the run's outputs complete."""
    task = ["robot=metaworld", "task=metaworld", "task.name=pick-place-v3"]
    data = tmp_path / "pick-place"
    run_app("lfud-record", *task, "num_demonstrations=2", f"output={data}", f"hydra.run.dir={tmp_path / 'rec'}")
    assert "recorded 2 demonstrations" in capsys.readouterr().out
    info = json.loads((data / "meta" / "info.json").read_text())
    assert info["robot_type"] == "sawyer" and info["features"]["observation.state"]["names"][0] == "right_j0"
    run_app("lfud-run", *task, f"dataset.root={data}", *TINY, *ONE_TRIAL, f"hydra.run.dir={tmp_path / 'run'}")
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["replay.trials"] == 1 and metrics["learn.num_demonstrations"] == 2
    trial = metrics["replay.per_trial"][0]
    assert trial["config"] == "pick-place-v3/seed_1000"
    assert "MetaWorld's success signal" in trial["reason"] or "no demonstration qualifies" in trial["reason"], trial
    # the Sawyer's dataset and library on the PR2's backend: refused before any work, naming both robots
    for app, args in (("lfud-run", [f"dataset.root={data}", f"hydra.run.dir={tmp_path / 'run_pr2'}"]),
                      ("lfud-replay", [f"library={tmp_path / 'run' / 'library'}", f"hydra.run.dir={tmp_path / 'replay_pr2'}"])):
        with pytest.raises(SystemExit):
            run_app(app, *args)
        assert "recorded with the robot 'sawyer', but the backend drives 'pr2'" in capsys.readouterr().err


def compose(config: str, overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from lfud.apps.common import CONFIG_DIR

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        return hydra_compose(config_name=config, overrides=overrides, return_hydra_config=True)


@pytest.mark.parametrize("override", ["robot=mujoco", "robot=metaworld", "task=whiteboard_survey", "policy=dmp", "frames=endpoint_cluster"])
def test_readme_config_options_compose(override):
    """The defaults the README names by their override: they compose and build."""
    from hydra.utils import instantiate

    cfg = compose("run", [override])
    group, option = override.split("=")
    assert cfg.hydra.runtime.choices[group] == option
    if group != "robot":  # building the robot starts a simulator; every lfud-run test does that
        assert type(instantiate(cfg[group])).__module__.startswith("lfud.")


LAUNCHERS = {  # id: (the README's overrides, the launcher class)
    "joblib": (["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"], "JoblibLauncher"),
    "joblib_2": (["hydra/launcher=joblib_2"], "JoblibLauncher"),
    "slurm": (["+sweep=example", "hydra/launcher=slurm", "hydra.launcher.partition=cpu"], "SlurmLauncher"),
    "submitit_slurm": (["hydra/launcher=submitit_slurm", "hydra.launcher.partition=cpu", "hydra.launcher.timeout_min=60",
                        "hydra.launcher.cpus_per_task=2", "hydra.launcher.mem_gb=8", "hydra.launcher.array_parallelism=64"], "SlurmLauncher"),
    "submitit_local": (["hydra/launcher=submitit_local"], "LocalLauncher"),
}


@pytest.mark.parametrize("launcher", list(LAUNCHERS), ids=list(LAUNCHERS))
def test_readme_launchers_compose(launcher):
    """The launchers' plugins are installed and take the README's fields (a SLURM cluster is not at hand;
    joblib and submitit_local sweeps run in tests/test_sweeps.py)."""
    from hydra.utils import get_class

    overrides, cls = LAUNCHERS[launcher]
    cfg = compose("run", overrides)  # (the swept values, segmenter=bparhmm,arhmm seed=..., run in test_readme_multirun_sweep_collect_and_plot)
    assert cfg.hydra.launcher._target_.endswith(cls) and get_class(cfg.hydra.launcher._target_).__name__ == cls
    for override in overrides:
        if override.startswith("hydra.launcher."):
            key, value = override.removeprefix("hydra.launcher.").split("=")
            assert str(cfg.hydra.launcher[key]) == value, override
    if launcher == "joblib_2":
        assert cfg.hydra.launcher.n_jobs == 2


# --------------------------------------------------------------------------------------------
# Sweeps, conversion tools, lerobot's viewer, the Python API, tools/
# --------------------------------------------------------------------------------------------
def test_readme_multirun_sweep_collect_and_plot(tmp_path, capsys):
    """``lfud-run --multirun segmenter=bparhmm,arhmm ...`` (basic launcher, 4 jobs), then the README's
    ``lfud-sweep-collect DIR --plot segmenter.num_iterations --hue segmenter --y replay.success_rate``
    and ``tools/plot_sweep.py --collect-only DIR``."""
    from lfud.sweeps import collect_sweep
    from lfud.sweeps import main as collect_main

    sweep = tmp_path / "multirun"
    tiny = [o for o in TINY if not o.startswith("segmenter.num_iterations=")]
    run_app("lfud-run", "--multirun", "segmenter=bparhmm,arhmm", "segmenter.num_iterations=10,20", "seed=0", *tiny, *ONE_TRIAL, f"hydra.sweep.dir={sweep}")
    table = collect_sweep(sweep)
    assert list(table["status"]) == ["ok"] * 4 and sorted(set(table["override.segmenter"])) == ["arhmm", "bparhmm"]
    assert collect_main([str(sweep), "--plot", "segmenter.num_iterations", "--hue", "segmenter", "--y", "replay.success_rate"]) == 0
    assert "4 jobs" in capsys.readouterr().out
    assert (sweep / "sweep.csv").is_file() and (sweep / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert run_tool("plot_sweep.py", "--collect-only", str(sweep), "--out", str(tmp_path / "plot.png")) == 0
    assert (tmp_path / "plot.png").read_bytes()[:4] == b"\x89PNG"


def test_readme_example_sweep_runs(tmp_path):
    """``lfud-run +sweep=example seed=0``: command-line keys replace the file's sweep (here all three: 1 job)."""
    from lfud.sweeps import collect_sweep

    sweep = tmp_path / "sweep"
    run_app("lfud-run", "+sweep=example", "seed=0", "segmenter=arhmm", "frames.distance_threshold=0.05", *TINY, *ONE_TRIAL, f"hydra.sweep.dir={sweep}")
    table = collect_sweep(sweep)
    assert list(table["status"]) == ["ok"] and table["override.segmenter"].tolist() == ["arhmm"]


def test_readme_conversion_tools_chain(tmp_path, monkeypatch, capsys):
    """The README's four conversion commands, with its relative paths, from one folder."""
    from lfud.convert.export import main as export_main
    from lfud.convert.labels import main as label_main
    from lfud.convert.recordings import main as convert_main
    from lfud.dataset import load_demonstrations

    monkeypatch.chdir(tmp_path)
    examples = REPO / "tools" / "examples" / "recordings"
    assert convert_main([str(examples), "--objects", str(examples / "objects.yaml"), "--output", "my_dataset"]) == 0
    run_app("lfud-learn", "dataset.root=my_dataset", "hydra.run.dir=outputs/my_dataset_learn", *TINY)
    labels = "outputs/my_dataset_learn/segmentation.npz"
    assert label_main(["my_dataset", "--labels", labels, "--output", "my_dataset_labelled"]) == 0
    assert export_main(["my_dataset", "--labels", labels, "--output", "my_skills"]) == 0
    assert len(load_demonstrations(tmp_path / "my_dataset_labelled")) == len(load_demonstrations(tmp_path / "my_dataset"))
    assert (tmp_path / "my_dataset_labelled" / "meta" / "lfud" / "skills.json").is_file()
    assert any((tmp_path / "my_skills").iterdir())


def test_readme_lerobot_dataset_viz(tmp_path):
    """lerobot's own viewer opens the embedded dataset (the README's command, output in tmp_path)."""
    env = {**{k: v for k, v in os.environ.items() if k != "RERUN"}, "HF_HUB_OFFLINE": "1"}  # RERUN=off (conftest) would record nothing
    done = subprocess.run([sys.executable, "-m", "lerobot.scripts.lerobot_dataset_viz", "--repo-id", "lfud/demonstrations",
                           "--root", str(REPO / "datasets" / "whiteboard_survey"), "--episode-index", "0", "--save", "1",
                           "--output-dir", str(tmp_path), "--num-workers", "0"], capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    (recording,) = tmp_path.glob("*.rrd")
    assert recording.stat().st_size > 10_000


def test_readme_python_segmenter_without_hydra():
    """The README's Python block (tiny): a plugin used from Python, no Hydra."""
    import numpy as np

    from lfud.plugins.segmenters.bparhmm import BPARHMM

    rng = np.random.default_rng(0)
    list_of_T_by_D_arrays = [np.cumsum(rng.normal(size=(40, 3)), axis=0) for _ in range(2)]
    segmentation = BPARHMM(seed=0, num_chains=1, num_iterations=5, n_jobs=1, progress=False).segment(list_of_T_by_D_arrays)
    assert [len(labels) for labels in segmentation.labels] == [40, 40]


HELP_TOOLS = ["bench_generate.py", "bench_pick_rules.py", "bench_segmentation_panel.py", "bench_chain_search.py", "bench_label_foreign.py", "bench_mocap6.py", "bench_whiteboard_segmentation.py", "bench_synthetic.py", "bench_segmenter_speed.py", "bench_simulation.py"]


@pytest.mark.parametrize("script", HELP_TOOLS)
def test_readme_tool_help(script, capsys):
    """Benchmarks that take minutes and write into tools/results: their options parse (``--help``)."""
    assert run_tool(script, "--help") == 0
    assert "usage:" in capsys.readouterr().out


TOOL_RUNS = {  # id: (script, arguments) -- each in seconds, writing into tmp_path only
    "bench_dmp.py": ("bench_dmp.py", []),
    "bench_perception.py": ("bench_perception.py", ["--num-configs=1", "--no-variants", "--refinements", "SUBPIX", "--timing-frames=1",
                                                    "--timing-repeats=1", "--output-dir={tmp}"]),
    "render_scene.py": ("render_scene.py", ["--out={tmp}"]),
    "render_rerun_screenshot.py --contents-only": ("render_rerun_screenshot.py", ["--rrd={rrd}", "--contents-only", "--contents={tmp}/contents.txt"]),
    "bench_kinematics.py": ("bench_kinematics.py", []),
    "bench_metaworld.py": ("bench_metaworld.py", ["--out={tmp}", "--tasks", "pick-place-v3", "--num-demos=2", "--num-configs=1", "--extra",
                                                  "segmenter.num_chains=1", "segmenter.num_iterations=20", "segmenter.n_jobs=1", "replay.n_jobs=1"]),
}


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c == "bench_kinematics.py" else c for c in TOOL_RUNS])
def test_readme_tool_runs(case, tmp_path, rerun_on, capsys):
    """Tools with a setting of seconds (``bench_kinematics.py`` has none: ~13 s, slow)."""
    script, args = TOOL_RUNS[case]
    rrd = tmp_path / "small.rrd"
    if "{rrd}" in " ".join(args):
        from lfud.viz import RerunVisualizer

        with RerunVisualizer(rrd):
            pass
    assert run_tool(script, *(a.format(tmp=tmp_path, rrd=rrd) for a in args)) == 0
    assert capsys.readouterr().out.strip()
    if script == "render_scene.py":
        assert (tmp_path / "scene_head_camera_after.png").read_bytes()[:4] == b"\x89PNG"
    if script == "bench_metaworld.py":  # the table's row: lfud's run, the expert and the nearest demonstration, one trial each
        row = json.loads((tmp_path / "results.json").read_text())[0]
        assert row["task"] == "pick-place-v3" and row["trials"] == 1 and row["expert"] == 1 and row["nearest_demo"] in (0, 1)
        assert "| pick-place-v3 |" in (tmp_path / "results.md").read_text()


def test_tools_find_their_checkout_by_their_own_path():
    """A tool that puts a folder on sys.path takes it relative to itself: an absolute path works only on one machine
    (tools/bench_dmp.py imported test_dmp from /work/main/tests)."""
    for script in sorted((REPO / "tools").glob("*.py")):
        assert not re.search(r"sys\.path\.(insert|append)\([^)]*['\"]/", script.read_text()), f"{script.name}: absolute path on sys.path"


# --------------------------------------------------------------------------------------------
# Every README snippet is in the table, and the table names real tests
# --------------------------------------------------------------------------------------------
_COMMAND = re.compile(r"^(\.venv/bin/)?(lfud-[a-z-]+|python|rerun)(?![\w:-])|^tools/(?!results/)[\w/]+\.(py|sh)\b")
_OVERRIDE = re.compile(r"^[+~]?[A-Za-z_][\w./-]*=\S*$")


def readme_snippets(text: str) -> list[str]:
    """The commands and overrides README ``text`` shows: each command line of a fenced ``bash`` block
    (continuations joined, comments dropped), the first line of every other fenced code block with a
    language (``python: ...``), and every inline code span that is a command or a list of overrides."""
    found: list[str] = []
    for lang, body in re.findall(r"```(\w*)\n(.*?)```", text, flags=re.S):
        if lang in ("bash", "sh"):
            for line in re.sub(r"\\\n\s*", " ", body).splitlines():
                line = re.sub(r"\s+#.*$", "", line).strip()
                if line and not line.startswith("#"):
                    found.append(" ".join(line.split()))
        elif lang:
            found.append(f"{lang}: {body.strip().splitlines()[0].strip()}")
    prose = re.sub(r"```.*?```", "", text, flags=re.S)
    for span in re.findall(r"`((?:[^`\n]|\n(?!\s*\n))+)`", prose):  # a code span may wrap lines, not paragraphs
        span = " ".join(span.split())
        if _COMMAND.match(span) or all(_OVERRIDE.match(token) for token in span.split()):
            found.append(span)
    return list(dict.fromkeys(found))


def _test_exists(ref: str) -> bool:
    """``test_x[id]`` of this file or ``test_file.py::test_x``: the function exists (and so does the id)."""
    file, _, name = ref.rpartition("::")
    source = (Path(__file__).parent / (file or THIS)).read_text()
    function, _, param = name.partition("[")
    defined = re.search(rf"^def {re.escape(function)}\(", source, flags=re.M) is not None
    return defined and (not param or f'"{param.removesuffix("]")}"' in source)  # ids are string literals of the file


def test_every_readme_command_is_covered():
    snippets = readme_snippets(README.read_text())
    missing = [s for s in snippets if s not in README_COVERAGE]
    assert not missing, ("README.md shows these without a test: add one to tests/test_readme_commands.py and list it in README_COVERAGE:\n  "
                         + "\n  ".join(missing))
    stale = [s for s in README_COVERAGE if s not in snippets]
    assert not stale, "README_COVERAGE lists snippets the README no longer shows:\n  " + "\n  ".join(stale)
    for snippet, tests in README_COVERAGE.items():
        if isinstance(tests, str):
            assert tests.startswith(("not run: ", "not an override: ")), snippet
            continue
        for ref in tests:
            assert _test_exists(ref), f"{snippet!r}: no test {ref}"


def test_readme_snippets_are_found_as_documented():
    text = ("Run `lfud-run seed=3` or `replay.n_jobs=1`; not `lfud-learn: error: x` nor `--where key=value` nor `tools/results/a.md`.\n"
            "```bash\n.venv/bin/lfud-run --multirun a=1 \\\n    b=2   # comment\n# only a comment\n```\n```python\nimport lfud\nx = 1\n```\n")
    assert readme_snippets(text) == [".venv/bin/lfud-run --multirun a=1 b=2", "python: import lfud", "lfud-run seed=3", "replay.n_jobs=1"]
    # a code span may wrap a line (and must not shift the pairing of the spans after it), but not a paragraph
    wrapped = "e.g. `lfud-learn: error: x; did you\nmean y?`), or `+segmentr.k=3`; and `seed=1`\n\nthen` nothing`"
    assert readme_snippets(wrapped) == ["+segmentr.k=3", "seed=1"]
