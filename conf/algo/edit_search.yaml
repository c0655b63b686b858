# Beyond the paper: demonstration editing as a single-step decision, solved by CEM (adadex.algos.edit_search).
# Settings: the `search` node (adadex.algos.edit_search.EditSearchConf); PPO's settings are unused.
name: edit_search
