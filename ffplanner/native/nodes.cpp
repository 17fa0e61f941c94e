// The node loop of ffplanner's transcription in compiled code: Pinocchio's analytic RNEA
// derivatives at every node of a grid, with the joint Jacobians and joint placements that
// the world-frame position outputs are computed from (ffplanner/model/system.py,
// System.evaluate_nodes). Called with Pinocchio's own Model and Data objects: the module
// links the libboost_python and libeigenpy that pinocchio's bindings registered them in.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>

#include <eigenpy/eigenpy.hpp>
#include <boost/python.hpp>

#include <stdexcept>
#include <string>

#define FFP_STR2(x) #x
#define FFP_STR(x) FFP_STR2(x)

namespace bp = boost::python;
using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using IdxVec = Eigen::Matrix<long, Eigen::Dynamic, 1>;

namespace {

void check_rows(const char *name, Eigen::Index rows, Eigen::Index want, Eigen::Index cols,
                Eigen::Index want_cols) {
  if (rows != want || cols != want_cols) {
    throw std::invalid_argument(std::string(name) + ": expected shape (" + std::to_string(want) +
                                ", " + std::to_string(want_cols) + "), got (" +
                                std::to_string(rows) + ", " + std::to_string(cols) + ")");
  }
}

// Q (N, nq), V and A (N, nv); DQ, DV, M (N nv, nv); TAU (N, nv); J (6 N, nv); joints: joint
// ids whose placements go to T (4 N len(joints), 4). M is returned symmetric (Pinocchio
// fills its upper triangle).
void rnea_derivatives(const pinocchio::Model &model, pinocchio::Data &data,
                      const Eigen::Ref<const RowMat> &Q, const Eigen::Ref<const RowMat> &V,
                      const Eigen::Ref<const RowMat> &A, Eigen::Ref<RowMat> DQ,
                      Eigen::Ref<RowMat> DV, Eigen::Ref<RowMat> M, Eigen::Ref<RowMat> TAU,
                      Eigen::Ref<RowMat> J, const Eigen::Ref<const IdxVec> &joints,
                      Eigen::Ref<RowMat> T) {
  const Eigen::Index nv = model.nv, nq = model.nq, N = Q.rows(), nj = joints.size();
  check_rows("Q", Q.rows(), N, Q.cols(), nq);
  check_rows("V", V.rows(), N, V.cols(), nv);
  check_rows("A", A.rows(), N, A.cols(), nv);
  check_rows("DQ", DQ.rows(), N * nv, DQ.cols(), nv);
  check_rows("DV", DV.rows(), N * nv, DV.cols(), nv);
  check_rows("M", M.rows(), N * nv, M.cols(), nv);
  check_rows("TAU", TAU.rows(), N, TAU.cols(), nv);
  check_rows("J", J.rows(), 6 * N, J.cols(), nv);
  check_rows("T", T.rows(), 4 * N * nj, T.cols(), 4);
  for (Eigen::Index i = 0; i < nj; ++i) {
    if (joints[i] < 0 || joints[i] >= model.njoints) {
      throw std::invalid_argument("joints: id " + std::to_string(joints[i]) + " out of range");
    }
  }
  Eigen::VectorXd q(nq), v(nv), a(nv);
  for (Eigen::Index k = 0; k < N; ++k) {
    q = Q.row(k).transpose();
    v = V.row(k).transpose();
    a = A.row(k).transpose();
    pinocchio::computeRNEADerivatives(model, data, q, v, a);
    data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();
    DQ.middleRows(k * nv, nv) = data.dtau_dq;
    DV.middleRows(k * nv, nv) = data.dtau_dv;
    M.middleRows(k * nv, nv) = data.M;
    TAU.row(k) = data.tau.transpose();
    J.middleRows(6 * k, 6) = data.J;
    for (Eigen::Index i = 0; i < nj; ++i) {
      T.middleRows(4 * (k * nj + i), 4) = data.oMi[joints[i]].toHomogeneousMatrix();
    }
  }
}

// Q (N, nq), V and TAU (N, nv): the forward dynamics (ABA) of every row into ACC (N, nv).
void aba(const pinocchio::Model &model, pinocchio::Data &data, const Eigen::Ref<const RowMat> &Q,
         const Eigen::Ref<const RowMat> &V, const Eigen::Ref<const RowMat> &TAU,
         Eigen::Ref<RowMat> ACC) {
  const Eigen::Index nv = model.nv, nq = model.nq, N = Q.rows();
  check_rows("Q", Q.rows(), N, Q.cols(), nq);
  check_rows("V", V.rows(), N, V.cols(), nv);
  check_rows("TAU", TAU.rows(), N, TAU.cols(), nv);
  check_rows("ACC", ACC.rows(), N, ACC.cols(), nv);
  Eigen::VectorXd q(nq), v(nv), tau(nv);
  for (Eigen::Index k = 0; k < N; ++k) {
    q = Q.row(k).transpose();
    v = V.row(k).transpose();
    tau = TAU.row(k).transpose();
    ACC.row(k) = pinocchio::aba(model, data, q, v, tau).transpose();
  }
}

}  // namespace

BOOST_PYTHON_MODULE(nodes_ext) {
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<IdxVec>();
  bp::scope().attr("PINOCCHIO_VERSION") = std::string(FFP_STR(FFP_PINOCCHIO_VERSION));
  bp::def("rnea_derivatives", &rnea_derivatives,
          "RNEA derivatives, torques, joint Jacobians and joint placements at every node.");
  bp::def("aba", &aba, "The forward dynamics (ABA) of every row.");
}
