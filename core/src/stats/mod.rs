//! Statistics of a run's time series: block means in bounded memory ([`track`]), the error of a
//! correlated mean ([`autocorr`]), where the initial transient ends ([`equilibration`]), and the
//! mean over independent replicas ([`replicas`]).

pub mod autocorr;
pub mod equilibration;
pub mod replicas;
pub mod track;
