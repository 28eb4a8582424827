//! Statistics of a run's time series: block means in bounded memory ([`track`]), the error of a
//! correlated mean ([`autocorr`]), where the initial transient ends ([`equilibration`]), the
//! mean over independent replicas ([`replicas`]), and how much a mean would still move in a
//! longer run as the lattice ages ([`ageing`]).

pub mod ageing;
pub mod autocorr;
pub mod equilibration;
pub mod replicas;
pub mod track;
