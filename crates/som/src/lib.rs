//! Self-organising classes with self-multiplication and self-extinction (the Copycat Hand paper, section 2.3).
#![deny(missing_docs)]
