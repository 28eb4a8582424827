//! Statistics of a run's time series: block means in bounded memory ([`track`]), the error of a
//! correlated mean ([`autocorr`]), where the initial transient ends ([`equilibration`]), the
//! mean over independent replicas ([`replicas`]), how much a mean would still move in a
//! longer run as the lattice ages ([`ageing`]), and what the place a search stopped adds to the
//! spread of its means ([`stopping`]), and the whole-period means of a deterministic stick-slip
//! cycle ([`cycles`]).

pub mod ageing;
pub mod autocorr;
pub mod cycles;
pub mod equilibration;
pub mod replicas;
pub mod stopping;
pub mod track;
