"""The configuration: the TOML/--set config resolved and checked (`_config`) into a `Config`
of frozen, typed sections (`_sections`), its [simulation] and [controller] sections made into the
rollout's options and the controller's parts (`_simulation_section`, `_controller_section`), the
cases (`_cases`) and the `Experiment` built from them (`_experiment`)."""
