"""The configuration: the TOML/--set config resolved and checked (`_config`), its [simulation]
section (`_simulation_section`), the cases (`_cases`) and the `Experiment` built from them
(`_experiment`)."""
