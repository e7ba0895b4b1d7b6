"""From design to firmware: the digital controller's constants (`_export`) and its C99 source
(`_c_code`)."""
