"""Identification data: records read and checked (`_records`), excitation signals
(`_excitation`), the plant under a recorded force (`_forced`) and an identification as a
distribution of plants (`_identified`)."""
