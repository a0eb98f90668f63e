"""The benchmarking wing: metrics, statistics, records, rollout, storage, runners, figures.

It sits on top of ``envs`` and ``planners`` and takes environments and policies as
objects; nothing in ``vo_gym``'s core imports it.
"""
