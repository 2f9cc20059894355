"""From methods to results: the registry of methods by name (`registry`), the paper's grids as
data (`suites`, read from lwail/suites/*.toml) and the runner that trains them on one machine or
a Ray cluster (`runner`, `suite_cli`), and the config reference the CLI prints
(`config_docs`)."""
