// The node loop of ffplanner's transcription in compiled code: Pinocchio's analytic RNEA
// derivatives at every node of a grid with the outputs and their Jacobians
// (ffplanner/model/system.py, System.evaluate_nodes), and the forward dynamics of the
// accuracy estimate's RK4 stages (ffplanner/analysis/defects.py). Called with Pinocchio's own Model and Data objects: the module
// links the libboost_python and libeigenpy that pinocchio's bindings registered them in.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/spatial.hpp>

#include <eigenpy/eigenpy.hpp>
#include <boost/python.hpp>

#include <stdexcept>
#include <string>
#include <vector>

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

// Q (N, nq), V and A (N, nv): Pinocchio's RNEA derivatives at every node into DQ, DV, M
// (N nv, nv; M symmetric, Pinocchio fills its upper triangle) and TAU (N, nv), and the
// outputs of world-frame frames into Y (N, ny) and JY (N ny, nv): output o is frame outputs[2 o], a position (outputs[2 o + 1] = 0: the
// translation, LOCAL_WORLD_ALIGNED Jacobian) or an orientation (1: log3(R_ref^T R) with
// R_ref = refs[3 o : 3 o + 3], Jacobian Jlog3 times the LOCAL angular Jacobian); row r of
// y is component rows[2 r + 1] of output rows[2 r] (ffplanner/model/output_kinematics.py).
void evaluate_nodes(const pinocchio::Model &model, pinocchio::Data &data,
                    const Eigen::Ref<const RowMat> &Q, const Eigen::Ref<const RowMat> &V,
                    const Eigen::Ref<const RowMat> &A, Eigen::Ref<RowMat> DQ,
                    Eigen::Ref<RowMat> DV, Eigen::Ref<RowMat> M, Eigen::Ref<RowMat> TAU,
                    Eigen::Ref<RowMat> Y, Eigen::Ref<RowMat> JY,
                    const Eigen::Ref<const IdxVec> &outputs, const Eigen::Ref<const RowMat> &refs,
                    const Eigen::Ref<const IdxVec> &rows) {
  const Eigen::Index nv = model.nv, nq = model.nq, N = Q.rows(), no = outputs.size() / 2;
  const Eigen::Index ny = rows.size() / 2;
  auto frames = [&](Eigen::Index o) { return outputs[2 * o]; };
  auto kinds = [&](Eigen::Index o) { return outputs[2 * o + 1]; };
  auto outs = [&](Eigen::Index r) { return rows[2 * r]; };
  auto comps = [&](Eigen::Index r) { return rows[2 * r + 1]; };
  check_rows("Q", Q.rows(), N, Q.cols(), nq);
  check_rows("V", V.rows(), N, V.cols(), nv);
  check_rows("A", A.rows(), N, A.cols(), nv);
  check_rows("DQ", DQ.rows(), N * nv, DQ.cols(), nv);
  check_rows("DV", DV.rows(), N * nv, DV.cols(), nv);
  check_rows("M", M.rows(), N * nv, M.cols(), nv);
  check_rows("TAU", TAU.rows(), N, TAU.cols(), nv);
  check_rows("Y", Y.rows(), N, Y.cols(), ny);
  check_rows("JY", JY.rows(), N * ny, JY.cols(), nv);
  check_rows("refs", refs.rows(), 3 * no, refs.cols(), 3);
  if (outputs.size() % 2 || rows.size() % 2) {
    throw std::invalid_argument("outputs, rows: (frame, kind) and (output, component) pairs expected");
  }
  for (Eigen::Index o = 0; o < no; ++o) {
    if (frames(o) < 0 || frames(o) >= static_cast<long>(model.frames.size())) {
      throw std::invalid_argument("outputs: frame id " + std::to_string(frames(o)) + " out of range");
    }
    if (kinds(o) != 0 && kinds(o) != 1) {
      throw std::invalid_argument("outputs: kind 0 (position) or 1 (orientation) expected");
    }
  }
  for (Eigen::Index r = 0; r < ny; ++r) {
    if (outs(r) < 0 || outs(r) >= no || comps(r) < 0 || comps(r) > 2) {
      throw std::invalid_argument("rows: row " + std::to_string(r) + " out of range");
    }
  }
  Eigen::VectorXd q(nq), v(nv), a(nv);
  pinocchio::Data::Matrix6x J6(6, nv);
  Eigen::Matrix<double, 3, Eigen::Dynamic> val(3, no);
  std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> jac(no, Eigen::MatrixXd::Zero(3, nv));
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
    // computeRNEADerivatives leaves the world-frame joint Jacobians in data.J and the
    // joint placements in data.oMi: the frame Jacobians follow from them
    for (Eigen::Index o = 0; o < no; ++o) {
      const auto fid = static_cast<pinocchio::FrameIndex>(frames(o));
      const pinocchio::SE3 &oMf = pinocchio::updateFramePlacement(model, data, fid);
      J6.setZero();
      if (kinds(o) == 0) {
        pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL_WORLD_ALIGNED, J6);
        val.col(o) = oMf.translation();
        jac[o] = J6.topRows<3>();
      } else {
        pinocchio::getFrameJacobian(model, data, fid, pinocchio::LOCAL, J6);
        const Eigen::Matrix3d E = refs.middleRows<3>(3 * o).transpose() * oMf.rotation();
        Eigen::Matrix3d Jl;
        pinocchio::Jlog3(E, Jl);
        val.col(o) = pinocchio::log3(E);
        jac[o] = Jl * J6.bottomRows<3>();
      }
    }
    for (Eigen::Index r = 0; r < ny; ++r) {
      Y(k, r) = val(comps(r), outs(r));
      JY.row(k * ny + r) = jac[outs(r)].row(comps(r));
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
  bp::def("evaluate_nodes", &evaluate_nodes,
          "RNEA derivatives, torques and world-frame outputs with their Jacobians at every node.");
  bp::def("aba", &aba, "The forward dynamics (ABA) of every row.");
}
