"""dosctl's benchmarks, outside the wheel.

Every timing is a ratio against a peer or a baseline measured in the same run on identical data.

Run from the repository root::

    uv run python -m benchmarks            # every benchmark
    uv run python -m benchmarks --quick    # smaller instances (a smoke run)
"""
