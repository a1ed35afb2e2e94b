//! Batched stepping of many environments (issue 4).
