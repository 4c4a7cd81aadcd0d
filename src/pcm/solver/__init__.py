"""The solver wing: statics by shooting, tracking, the verdicts, results, strain, modes
and dynamics; the only wing that opens the engine (docs/architecture.md)."""
